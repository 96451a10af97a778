"""The Adaptive Compliance Policy: configuration, model, data, checkpoints (torch)."""
