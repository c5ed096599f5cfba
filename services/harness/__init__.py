"""The in-process simulation: the lockstep loop of one robot, batches of paths, the demo course."""
