"""drive-model: queues figure paths, runs the motion state machine, reports (the 2006 report's DriveModel)."""
