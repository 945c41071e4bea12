"""Initial guesses for the planner: the strategies, the cost-field path, the bounded RRT."""
