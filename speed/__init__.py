"""Speed measurements of hadq-env against its peers and two reference grids."""
