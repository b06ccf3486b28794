"""The layout of eq. 4's goal vectors in every file: alpha, G and their labels.

Scenario files, ``results.json``, feedback files and the preference tools all read
and write goal preferences alpha and goal costs G as vectors in this order; the
reproduction's goal terms (``reproduction.terms.EQ4_TERMS``) follow it.
"""

from __future__ import annotations

GOAL_NAMES = ("joint_angles", "hand_path", "hand_dot", "laterality")
"""Eq. 4's goals G1..G4, in the order of alpha and G."""

N_GOALS = len(GOAL_NAMES)
"""The length of alpha and G."""
