"""The geometry server: world model, robots, SMP, planner, INT and the symbolic abstractions."""
