"""Dataset loaders with ground truth, for tests and benchmarks (data is never bundled)."""
