"""Readers and writers of recorded multi-robot data sets (real robots' logs)."""
