# The default curriculum (the same as `liftpath train` without --config): the plain network (a
# small MLP, nothing scripted inside it or its ONNX graph) learning C1 -> C2 -> C3 by PPO from
# scratch, without demonstrations, on random lifts of the case-study modules. Each stage ends
# on its held-out success criterion or its step budget. Every field is documented in
# docs/training.md ("Learning from scratch" for why each setting is what it is);
# configs/residual.yaml is the residual baseline with the scripted operator inside.
seed: 0
site: null            # the embedded case study
n_tasks: 256          # random training lifts per stage
task_seed: 0
eval_episodes: 512    # a criterion met on 256 lifts (96.1 %) gave 92.5 % on 1,000 more
eval_seed: 1000003
max_steps: 500        # 250 s of crane time
reward: shaped          # progress along the way in and over the site, a bounded fine term
mid_lift_starts: 0.5    # half the training lifts start part-way along their way (redrawn)
close_starts: 0.25      # a quarter start close to an obstacle or the other crane: C1 97-98 % ->
                        # 99.4-99.6 % held out over three seeds (docs/training.md)
close_starts_gated: false  # true: C1's close starts wait for both cranes to lift (seed 1's
                           # C1 learned both cranes, seed 0's chain lost C3; docs/training.md)
corridor_radius_from_m: 2.5   # training corridors of 2.5 m radius at first, narrowing to the site's
corridor_narrowed_by: 0.6     # 0.5 m by 60 % of the budget (held-out lifts: always the site's)
release_distance_from_m: 1.0  # the release tolerance d_off too, from 1 m to the cranes' 0.3 m
updates_per_chunk: 10
eval_every_steps: 1000000
checkpoint_every: 4
ppo:
  hidden: [64, 64]
  residual: false
  share_params: true        # one network for both cranes: C1 97-98 % over three seeds, where one
                            # network a crane learned its crane's lifts or none (47.9-94.9 %)
  normalize_obs: true
  normalize_reward: false   # the shaped reward has a fixed scale
  init_log_std: -0.5        # sigma 0.6: exploration that reaches the pick-up point ...
  min_log_std: -1.0         # ... and never falls under 0.37
  ent_coef: 0.0             # 0.01 kept the hook hovering over the pick-up point
  num_envs: 2048            # 65,536 steps an update ...
  num_steps: 32
  update_epochs: 4          # ... and 64 gradient steps an update
  num_minibatches: 16
  gamma: 0.995
  gae_lambda: 0.95
  clip_eps: 0.2
  vf_coef: 0.5
  lr: 0.0003
  max_grad_norm: 0.5
stages:  # 30 M steps at most each; every stage hands on the best policy its held-out checks saw
  c1: {success: 0.99, max_collision: 0.0, min_env_steps: 300000, max_env_steps: 30000000}
  # C2 and C3 start from a network that already sets down within the site's tolerances:
  # widening them again costs it (C2 44.9 % held out with them, 61.3 % without; docs/training.md)
  # C2 and C3 charge action means beyond the drives' range (bound_coef): a C1 network slews at
  # a mean of 3-4.6 with sigma 0.37, so every sample is the same clipped command and PPO cannot
  # learn to go the long way round the parked crane (C2: 61.3 % -> 89.1 %; docs/training.md)
  c2: {success: 0.98, max_collision: 0.02, min_env_steps: 300000, max_env_steps: 30000000,
       corridor_radius_from_m: 0, release_distance_from_m: 0, ppo: {bound_coef: 0.05}}
  # C3 rehearses C1 and C2 (40 % of its training lifts) so that one network keeps every stage:
  # without it seed 1's C3 policy did 18.8 % of C1 lifts, with it 87.3 % (docs/training.md)
  # and trains 15 M steps at least, so that the rehearsal has the time to win C1 back (after C2
  # alone, 41 % of C1 lifts: a C3 that met its criterion in 1.3 M steps kept that)
  c3: {success: 0.95, max_collision: 0.05, min_env_steps: 15000000, max_env_steps: 30000000,
       corridor_radius_from_m: 0, release_distance_from_m: 0, rehearse: 0.4,
       ppo: {bound_coef: 0.05}}
