# The default curriculum (configs/default.yaml) with the operator as a teacher where C2 and C3
# collide: the demonstrations arm that learns C2 (docs/training.md, "The whole chain with the
# replay teacher"). A fifth of the episodes that end restart from a state 16-31 steps before a
# recent collision (failure replay), and on those episodes' first 32 steps PPO's loss gains the
# squared distance from the network's mean action to the operator's (with its rules for the other
# crane). Everywhere else PPO trains alone. C1 trains as the default's: the teacher answers C2's
# collisions with the parked crane, and in C1 the default collides in under 1 % of its lifts.
stages:
  c1: {success: 0.99, max_collision: 0.0, min_env_steps: 300000, max_env_steps: 30000000}
  c2: {success: 0.98, max_collision: 0.02, min_env_steps: 300000, max_env_steps: 30000000,
       corridor_radius_from_m: 0, release_distance_from_m: 0,
       ppo: {bound_coef: 0.05, failure_replay: 0.2, failure_replay_lead: 16, replay_teacher: 1.0}}
  c3: {success: 0.95, max_collision: 0.05, min_env_steps: 15000000, max_env_steps: 30000000,
       corridor_radius_from_m: 0, release_distance_from_m: 0, rehearse: 0.4,
       ppo: {bound_coef: 0.05, failure_replay: 0.2, failure_replay_lead: 16, replay_teacher: 1.0}}
