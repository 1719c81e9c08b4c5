"""The DMP engine: numpy and scipy only, pure functions and frozen dataclasses."""
