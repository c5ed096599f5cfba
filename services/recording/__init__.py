"""Recordings of the bus as MCAP files: record, read back, replay, evaluate (docs/guide/recording.md)."""
