"""Experiments: scenario files, single runs scored against the truth, Monte Carlo studies."""
