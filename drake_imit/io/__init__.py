"""The scenario: the one typed configuration of a run."""
