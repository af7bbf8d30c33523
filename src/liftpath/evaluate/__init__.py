"""Plan metrics and the planner benchmark."""
