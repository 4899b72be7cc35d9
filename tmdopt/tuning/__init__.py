"""Tuning: the problem, the solver, the front ends."""
