"""Baselines the benchmark compares DO-EKFRes with: Sage-Husa AEKF and MI-ELM.

Coulomb counting, the third baseline, lives in :mod:`dosoc_ros.estimation.coulomb`.
"""
