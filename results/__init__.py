"""Results store, comparison, report and gate. Later issues."""
