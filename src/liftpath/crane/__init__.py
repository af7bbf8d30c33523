"""Tower-crane kinematics, limits, load chart and the crane's parts as boxes."""
