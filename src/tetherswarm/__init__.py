"""tetherswarm: closed-loop motion control of robotic swarms with tethers of mobile sensors.

Implements Eshaghi, Rogers, Nejat, Benhabib, "Closed-Loop Motion Control of Robotic
Swarms - A Tether-Based Strategy", IEEE T-RO 38(6), 2022. Units are millimetres and
radians throughout; see ``DESIGN.md`` in the repository for the conventions.
"""

__version__ = "0.1.0"
