"""Parameters of the online controller."""

from __future__ import annotations

from dataclasses import dataclass, field

from tetherswarm.estimation.integrity import IntegrityParams
from tetherswarm.estimation.types import LocalizerParams


@dataclass(frozen=True)
class ControllerParams:
    """Settings of the three-stage controller (paper IV.B, Algorithm 1).

    Parameters
    ----------
    max_error : float
        ``e_mmax`` [mm]: stop correcting once the estimated motion error (eq. 18) is below.
    max_corrections : int
        ``n_cormax``: at most this many corrective steps per configuration.
    localizer : LocalizerParams
        The estimator and its options.
    sensor_feedback : bool
        Place sensors with local feedback (guarded drops, outward formation, sensor
        correction against the stationary team). ``False``: purely open-loop placement.
    max_sensor_corrections : int
        Corrective steps of sensors that lost their predecessor, per stage.
    routing : bool
        Route every move along the shortest path through the known obstacles where the
        straight leg would pass too close (:mod:`~tetherswarm.control.routing`). ``False``:
        the paper's straight legs only.
    body_radius : float
        Radius of a member's body [mm] that routes keep from obstacles (0: points).
    integrity : IntegrityParams or None
        Consistency tests of every localization, their re-solve, and the lost-member
        checks of the tether strategy; None: off (the estimates are used untested).
    """

    max_error: float = 1.0
    max_corrections: int = 5
    localizer: LocalizerParams = field(default_factory=LocalizerParams)
    sensor_feedback: bool = True
    max_sensor_corrections: int = 3
    routing: bool = True
    body_radius: float = 0.0
    integrity: IntegrityParams | None = field(default_factory=IntegrityParams)
