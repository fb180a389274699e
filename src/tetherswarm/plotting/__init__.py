"""Plotting: figures of plans, runs and studies (a leaf: nothing below imports it)."""
