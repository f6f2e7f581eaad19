"""Noise schedules and samplers, kept apart from the networks (``hsi_sim.model``)."""
