"""Tests of tetherswarm.estimation."""
