"""Tests of tetherswarm.models."""
