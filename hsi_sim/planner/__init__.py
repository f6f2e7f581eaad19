"""Instruction -> grounded stages: decomposition into stages and grounding of words to the scene."""
