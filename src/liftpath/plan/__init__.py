"""Planning: classical planners and the timing of lift paths."""
