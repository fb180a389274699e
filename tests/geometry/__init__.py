"""Tests of tetherswarm.geometry."""
