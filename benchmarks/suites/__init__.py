"""The benchmark suites: their harnesses and reports, and their definitions for ``python -m benchmarks``."""
