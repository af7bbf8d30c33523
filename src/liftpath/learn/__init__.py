"""Learning: PPO for one and two cranes (jitted end to end), the C1 -> C2 -> C3 curriculum,
checkpoints, evaluation, and demonstrations with BC and GAIL. Policies are written and run through
``liftpath.policy``; the learner never imports the planners."""
