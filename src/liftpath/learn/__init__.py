"""Learning: PPO for one and two cranes (jitted end to end), the C1 -> C2 -> C3 curriculum,
checkpoints and evaluation."""
