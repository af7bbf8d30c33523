# The default curriculum with the plain network: no scripted operator inside the policy
# (residual: false), PPO from scratch. Everything else as configs/default.yaml.
ppo:
  residual: false
