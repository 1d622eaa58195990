"""Local Gaussian-process regression of an inverse map, learned on-line (seed 003)."""
