"""Imports every component module so that each registers its names (optional extras lazily)."""

from algorithms import acquisition, acquisition_fpfh, motion, predictors, stereo, targets, tracking  # noqa: F401
