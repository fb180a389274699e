"""Estimation: beliefs, swarm localization (Appendix B and joint MAP), the Cramér-Rao bound."""
