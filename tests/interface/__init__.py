"""Tests of tetherswarm.interface."""
