"""drive-model: queues figure paths, runs the motion state machine, reports (seed DriveModel)."""
