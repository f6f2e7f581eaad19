"""Networks (text, scene and goal encoders, the motion denoiser, the stage scheduler), their
configurations and checkpoints. Noise schedules and samplers live apart in ``hsi_sim.diffusion``."""
