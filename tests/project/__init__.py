"""The docs against the code, the release, the benchmark scripts."""
