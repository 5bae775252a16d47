"""Sweeps: samplers of start/target pairs, the engines a worker runs, the resumable store, the runner."""
