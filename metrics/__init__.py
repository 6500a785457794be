"""Metrics: pure functions scoring estimates against truth. Later issues."""
