"""Benchmark harnesses (DESIGN §7); run them as ``python -m benchmarks.<name>``."""
