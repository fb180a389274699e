"""Control: the robot interface (SwarmIO), the three-stage controller, baselines, re-planning.

Nothing in this package reads true positions: it sees only what :class:`SwarmIO` returns.
"""
