"""Benchmarks: tick timing, the scenarios x solvers tracking suite, estimator accuracy."""
