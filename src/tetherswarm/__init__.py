"""tetherswarm: closed-loop motion control of robotic swarms with tethers of mobile sensors.

Implements Eshaghi, Rogers, Nejat, Benhabib, "Closed-Loop Motion Control of Robotic
Swarms - A Tether-Based Strategy", IEEE T-RO 38(6), 2022. Units are millimetres and
radians throughout; docs/ARCHITECTURE.md describes the conventions and the layers.
"""

import os as _os

# The estimators solve many small dense and sparse systems; a multi-threaded BLAS spends
# more time synchronising threads than computing on them (measured ~10x slower localization
# on this project's 2-core machines), and Monte Carlo studies parallelise over processes
# anyway. Only takes effect when tetherswarm is imported before numpy; a user's explicit
# setting wins.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    _os.environ.setdefault(_var, "1")

__version__ = "0.1.0"
