"""Imports every component module so that each registers its names (optional extras lazily)."""

from algorithms import acquisition, acquisition_fpfh, motion, predictors, stereo, tracking  # noqa: F401
