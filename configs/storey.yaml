# The default curriculum (configs/default.yaml) with half of every stage's lifts set down beside
# modules already set: for each of those lifts, each of the four modules nearest its place (0.05 m
# away along a row of the case study, 2 m across its corridor) stands there with even odds, an
# obstacle for both cranes, as the later lifts of a storey meet them (`liftpath plan-storey
# --method rl`). The held-out lifts have the same share. docs/training.md, "Set-downs between set
# modules".
set_neighbours: 0.5
