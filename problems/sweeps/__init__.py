"""Shipped sweep files: many scenarios from one base scenario (see drake_imit.analysis.sweep)."""
