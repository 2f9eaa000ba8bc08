"""Test configuration: property-based tests run derandomised, so every run draws the same cases."""

from hypothesis import settings

settings.register_profile("deterministic", derandomize=True, database=None)
settings.load_profile("deterministic")
