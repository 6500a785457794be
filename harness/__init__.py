"""proxbench harness: core types, runner, cache, provenance and the command line."""
