"""Demonstrations and their encoding (the paper's Section II): the synthetic demonstrator,
recordings, keypoints, HMMs, weights.
"""
