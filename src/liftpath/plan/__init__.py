"""Classical planners on the clearance engine: A*, RRT* (OMPL), a genetic algorithm, dual-crane
coordination, time parameterisation and the motion certificate. See ``docs/planning.md``."""
