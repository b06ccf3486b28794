"""What runs on a result or many: tables, figures, the replay, preferences, sweeps, benchmarks."""
