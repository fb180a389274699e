"""Offline tether planning (paper III.A, IV.A): formation, allocation, sensor paths."""
