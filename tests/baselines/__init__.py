"""The learners, the studies and the benchmark's registry."""
