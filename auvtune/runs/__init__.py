"""Runs on disk: config files, run folders and atomic writes, checkpoints and resume,
batches."""
