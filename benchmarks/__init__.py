"""Speed benchmarks of hadq-env against its peers and two reference grids."""
