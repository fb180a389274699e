"""Geometry: SE(2) helpers, line of sight and shortest paths."""
