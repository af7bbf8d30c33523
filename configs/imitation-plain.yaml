# Knowledge transfer for the plain network (residual: false, no scripted operator inside the
# policy): C1 starts from scripted-operator demonstrations (noisy executions, clean labels), then
# C2 and C3 transfer as in configs/imitation.yaml. Settings from short C1 trials on the 2-core
# machine (docs/training.md, "Imitation"): with them C1 reaches 94 % held-out success right after
# pre-training and its 99 % criterion within about 250,000 PPO steps.
seed: 0
n_tasks: 256
eval_episodes: 256
max_steps: 500
updates_per_chunk: 10
demo_episodes: 512    # about 160,000 rows: the clone needs many states to generalise
demo_noise: 0.3
reward: paper         # the settings of configs/residual.yaml, where these were measured
mid_lift_starts: 0.0
close_starts: 0.0
corridor_radius_from_m: 0.0
release_distance_from_m: 0.0
corridor_narrowed_by: 0.5
ppo:
  num_envs: 4096
  num_steps: 16
  update_epochs: 2
  num_minibatches: 4
  init_log_std: -1.6
  min_log_std: -5.0
  normalize_reward: true
  share_params: false
  residual: false
  hidden: [64, 64]
  normalize_obs: false  # the observations are already scaled to [-1, 1]; running statistics
                        # that move once PPO's own rollouts come in shift the clone's inputs
                        # and undo the cloning within the first updates
  demo_buffer: 65536
  bc:
    pretrain_steps: 20000
    strength: 5.0       # strong enough to hold the clone while the critic learns...
    steps: 2000000      # ...falling to 0 over 2 M steps
    batch_size: 512
    loss: loglik        # also fits the standard deviation, so exploration starts small
  gail: {strength: 0.1}
stages:
  c1:
    success: 0.99
    max_env_steps: 4000000
    demos: [scripted, scripted]
  c2: {success: 0.98, max_collision: 0.02, max_env_steps: 8000000, demos: [c1, c1]}
  c3: {success: 0.95, max_collision: 0.05, max_env_steps: 6000000, demos: [c1, c2]}
