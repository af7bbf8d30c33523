# The residual baseline: the scripted operator inside the policy plus a learned correction, on
# the paper's Tables 1-2 reward (docs/training.md, "The residual baseline"). PPO on the
# correction drifts downwards, and every stage hands on the policy it started from: this is a
# baseline and a demonstrator, not a learner. Every field differing from the default
# (configs/default.yaml, the plain network learning from scratch) is set here.
seed: 0
site: null            # the embedded case study
n_tasks: 256          # random training lifts per stage
task_seed: 0
eval_episodes: 256
eval_seed: 1000003
max_steps: 500        # 250 s of crane time
reward: paper         # the paper's Tables 1-2
mid_lift_starts: 0.0  # every training lift starts at its start
close_starts: 0.0
corridor_radius_from_m: 0.0   # the site's corridors and release tolerance throughout
release_distance_from_m: 0.0
corridor_narrowed_by: 0.5
updates_per_chunk: 10
eval_every_steps: 1000000
checkpoint_every: 4
ppo:
  num_envs: 4096        # C1 and C2: 2,048 per crane (one lane each, see docs/training.md)
  num_steps: 16
  update_epochs: 2
  num_minibatches: 4
  gamma: 0.995
  gae_lambda: 0.95
  clip_eps: 0.2
  vf_coef: 0.5
  ent_coef: 0.0
  lr: 0.0003
  max_grad_norm: 0.5
  hidden: [64, 64]
  init_log_std: -1.6
  min_log_std: -5.0
  normalize_obs: true
  normalize_reward: true
  residual: true
  share_params: false
stages:
  # every stage trains at least min_env_steps, then ends on its criterion; it hands on the best
  # policy its held-out checks saw (the first check is of the policy it starts from)
  c1: {success: 0.99, max_collision: 0.0, min_env_steps: 300000, max_env_steps: 2000000}
  c2: {success: 0.98, max_collision: 0.02, min_env_steps: 1000000, max_env_steps: 4000000,
       ppo: {lr: 0.00005}}
  c3: {success: 0.95, max_collision: 0.05, min_env_steps: 500000, max_env_steps: 3000000,
       ppo: {lr: 0.00005}}
