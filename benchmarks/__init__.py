"""roacert's benchmark suite, run from a source checkout: ``python -m benchmarks --help``."""
