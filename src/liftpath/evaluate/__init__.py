"""Plan metrics, running one planning method as the commands do (``run``), and the planner
benchmark."""
