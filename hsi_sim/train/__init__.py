"""Training: cached corpus windows, the generator and scheduler loops, resumable state."""
