"""The robot interface: the messages between the algorithms and the robots.

The lowest layer above the world model. :mod:`~tetherswarm.interface.swarm_io` holds what
planning, estimation and control may see (:class:`~tetherswarm.interface.swarm_io.SwarmIO`
and its message types); nothing here holds or returns true positions.
"""
