"""Utilities every stage uses: errors, input limits, atomic output, TOML, workers,
progress, the typed loader.
"""
