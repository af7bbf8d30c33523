# The demonstrations arm of the default curriculum (configs/default.yaml): the same plain network
# and design, each stage warm-started by behavioural cloning of the scripted operator
# (docs/training.md, "Cloning into today's default design"). C1 clones the operator alone, C2 and
# C3 the operator with its rules for the other crane; a low noise floor keeps PPO's rollouts
# close to the clone (at the default floor PPO unlearns it). Everything else is the default's.
demo_episodes: 512    # noisy executions, clean labels: 160,000-190,000 rows a stage
demo_noise: 0.3
ppo:
  min_log_std: -3.0   # sigma 0.05 at the least (the default: 0.37)
  demo_buffer: 65536
  bc: {pretrain_steps: 20000, strength: 5.0, steps: 2000000, batch_size: 512, loss: loglik}
stages:
  c1: {success: 0.99, max_collision: 0.0, min_env_steps: 300000, max_env_steps: 6000000,
       demos: [scripted, scripted]}
  # C2 peaks within 10 M steps and collapses after (seed 0: 94.7 % at 6.6 M, 0-3 % from 12 M on)
  c2: {success: 0.98, max_collision: 0.02, min_env_steps: 300000, max_env_steps: 20000000,
       corridor_radius_from_m: 0, release_distance_from_m: 0, demos: [operator, operator],
       ppo: {bound_coef: 0.05, bc: {steps: 3000000}}}
  # C3 trains 15 M steps at least, as the default's, so that the rehearsal wins C1 back (seed 0
  # ended at 6.6 M steps with 97.7 % of C3's lifts and 0 % of C1's)
  c3: {success: 0.95, max_collision: 0.05, min_env_steps: 15000000, max_env_steps: 20000000,
       corridor_radius_from_m: 0, release_distance_from_m: 0, rehearse: 0.4,
       demos: [operator, operator], ppo: {bound_coef: 0.05, bc: {steps: 3000000}}}
