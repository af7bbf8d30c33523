# A tiny curriculum for smoke tests: a few updates per stage, no success required.
n_tasks: 16
eval_episodes: 16
max_steps: 120
updates_per_chunk: 2
eval_every_steps: 1
checkpoint_every: 1
ppo:
  num_envs: 16
  num_steps: 16
  num_minibatches: 2
  update_epochs: 1
  hidden: [16, 16]
stages:
  c1: {success: 1.01, max_env_steps: 1024}
  c2: {success: 1.01, max_env_steps: 1024}
  c3: {success: 1.01, max_env_steps: 1024}
