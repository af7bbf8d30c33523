# The residual curriculum (configs/residual.yaml) with the paper's knowledge transfer
# (docs/training.md, "Imitation"): crane 1's and crane 2's C1 demonstrations pre-train C2; in
# C3 crane 1 starts from its C1 demonstrations and crane 2 from its C2 trajectories.
# The runner records each stage's demonstrations at its end (demo_episodes episodes of its
# trained policy, successful ones kept).
seed: 0
site: null
n_tasks: 256
task_seed: 0
eval_episodes: 256
eval_seed: 1000003
max_steps: 500
updates_per_chunk: 10
eval_every_steps: 1000000
checkpoint_every: 4
demo_episodes: 256
demo_noise: 0.2
demo_seed: 2000003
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
  residual: true
  hidden: [64, 64]
  demo_buffer: 16384
  bc:                       # ML-Agents' behavioral_cloning
    pretrain_steps: 2000    # Adam steps of cloning before PPO
    strength: 0.5           # weight of the cloning loss in PPO's loss at the start...
    steps: 1000000          # ...falling linearly to 0 over these environment steps
    batch_size: 512
    lr: 0.001
    loss: mse
  gail:                     # ML-Agents' gail reward signal
    strength: 0.1           # reward = env reward + 0.1 x -log(1 - D) per working step
    hidden: [64, 64]
    lr: 0.001
    epochs: 1
    use_actions: true
    gradient_penalty: 10.0
    reward_clip: 10.0
stages:                     # configs/residual.yaml's stages, plus the demos
  c1: {success: 0.99, max_collision: 0.0, min_env_steps: 300000, max_env_steps: 2000000}
  c2: {success: 0.98, max_collision: 0.02, min_env_steps: 1000000, max_env_steps: 4000000,
       ppo: {lr: 0.00005}, demos: [c1, c1]}
  c3: {success: 0.95, max_collision: 0.05, min_env_steps: 500000, max_env_steps: 3000000,
       ppo: {lr: 0.00005}, demos: [c1, c2]}
