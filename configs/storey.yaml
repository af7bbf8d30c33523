# The default curriculum (configs/default.yaml) with half of every stage's lifts set down beside
# modules already set: for each of those lifts, each of the four modules nearest its place (0.05 m
# away along a row of the case study, 2 m across its corridor) stands there with even odds, an
# obstacle for both cranes, as the later lifts of a storey meet them (`liftpath plan-storey
# --method rl`). The held-out lifts have the same share. C3 trains with a noise floor of sigma 0.1
# instead of 0.37. Measured as a fine-tune of the bundled policy (`liftpath train --stage c3
# --init bundled --config configs/storey.yaml`): lifts with set neighbours 15.2 % -> 32.0 %,
# collisions 84.6 % -> 6.2 %, the rest hovering to the time limit; not adopted
# (docs/training.md, "Set-downs between set modules").
set_neighbours: 0.5
stages:
  c3: {success: 0.95, max_collision: 0.05, min_env_steps: 15000000, max_env_steps: 30000000,
       corridor_radius_from_m: 0, release_distance_from_m: 0, rehearse: 0.4,
       ppo: {bound_coef: 0.05, min_log_std: -2.3}}
