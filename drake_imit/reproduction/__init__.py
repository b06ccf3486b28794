"""Reproduction (the paper's Sections III-IV): condition models, candidates, the cost, the
baseline, the program and its solvers.
"""
