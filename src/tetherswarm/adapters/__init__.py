"""Adapters: the robot interface implemented by simulators someone else wrote.

Each adapter is a :class:`~tetherswarm.interface.swarm_io.SwarmIO` with the same public surface
as :class:`~tetherswarm.simulation.SimulatedSwarm`, so the planner, estimator, controller and
experiment layer run on it unchanged. Adapters are leaves: nothing in the library imports them
except lazily, by name, when a user asks for that backend.

- :mod:`tetherswarm.adapters.irsim`: IR-SIM (PyPI ``ir-sim``, the ``irsim`` extra).
"""
