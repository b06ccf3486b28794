"""Shipped sweep files: many scenarios from one base scenario (analysis.sweep_grid)."""
