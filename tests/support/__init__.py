"""Helpers the tests share (and the benchmarks that reuse a test reference)."""
