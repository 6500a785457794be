"""Scenarios: validated specs and the ground truth they imply (a pure function of the spec)."""
