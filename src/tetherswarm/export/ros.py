"""A plan or a run as files a robot stack reads: waypoint CSVs and ROS 2 bags (MCAP).

Plan (``tetherswarm export-plan``):

- one CSV per member (``R1.csv`` ..., ``S1.csv`` ...): the member's path in the global frame,
  ``seq, step, waypoint, x, y`` with ``x, y`` in metres (``x_m``) or millimetres (``x_mm``);
  ``step`` is the configuration (robots) or the tether (sensors) the point leads to, and
  ``waypoint`` is 1 for a planned waypoint (eq. 5), 0 for a vertex of the obstacle-free leg
  between two waypoints;
- a ROS 2 bag (MCAP storage): ``/tetherswarm/<member>/path`` (``nav_msgs/msg/Path``, one
  message per member: the same points as its CSV) and ``/tetherswarm/tether_nodes``
  (``geometry_msgs/msg/PoseArray``, one message per tether in execution order, its nodes).

Run (``tetherswarm export-run``): ``/tetherswarm/true/poses`` (``PoseArray`` of every member's
true pose at each recorded motion sample), ``/tetherswarm/estimate/robots`` (the controller's
belief of the robots after each localization) and, per configuration,
``/tetherswarm/desired/robots``.

ROS works in metres (REP 103), so bags are in metres whatever the CSV unit; frame ``map`` is
the global frame G. A plan has no clock: message ``k`` of a topic is stamped ``k`` seconds
(paths at 0 s); a run's frame ``k`` is stamped ``k * FRAME_PERIOD_S``. The ``ros`` extra
(``rosbags``, pure Python) writes and reads the bags.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from tetherswarm.errors import TetherswarmError
from tetherswarm.planning.serialize import sensor_id
from tetherswarm.planning.types import Plan

FloatArray = NDArray[np.float64]

#: Seconds between two recorded frames of a run in its bag.
FRAME_PERIOD_S = 0.1

FRAME_ID = "map"

Unit = Literal["m", "mm"]


# --- member paths ----------------------------------------------------------------------------
def member_paths(plan: Plan) -> dict[str, FloatArray]:
    """Each member's path as rows ``(step, waypoint, x_mm, y_mm)``, robots first.

    A robot's path is its desired position at ``C_0 .. C_n`` (``step`` = i). A sensor's is its
    eq. (5) waypoints joined by their obstacle-free legs (``step`` = the tether the point
    leads to, ``waypoint`` = 1 at the waypoints themselves).
    """
    out: dict[str, FloatArray] = {}
    n_R = plan.configurations[0].p_GR.shape[0]
    for r in range(n_R):
        rows = [(i, 1, *c.p_GR[r]) for i, c in enumerate(plan.configurations)]
        out[f"R{r + 1}"] = np.array(rows, dtype=float)
    for s in range(plan.sensor_paths.shape[0]):
        waypoints = plan.sensor_paths[s]
        legs = plan.sensor_legs[s] if s < len(plan.sensor_legs) else ()
        rows = [(0, 1, *waypoints[0])]
        for t in range(1, len(waypoints)):
            leg = legs[t - 1] if t - 1 < len(legs) else np.zeros((0, 2))
            for p in leg[1:-1] if len(leg) > 2 else ():
                rows.append((t, 0, *p))
            rows.append((t, 1, *waypoints[t]))
        out[sensor_id(s)] = np.array(rows, dtype=float)
    return out


def write_waypoint_csvs(plan: Plan, out: str | os.PathLike[str], unit: Unit = "m") -> list[Path]:
    """Write ``out/<member>.csv`` for every member (see the module notes)."""
    if unit not in ("m", "mm"):
        raise ValueError(f"unit: must be 'm' or 'mm', got {unit!r}")
    scale = 1e-3 if unit == "m" else 1.0
    d = Path(out)
    d.mkdir(parents=True, exist_ok=True)
    written = []
    for name, rows in member_paths(plan).items():
        path = d / f"{name}.csv"
        with path.open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["seq", "step", "waypoint", f"x_{unit}", f"y_{unit}"])
            for k, (step, wp, x, y) in enumerate(rows):
                w.writerow([k, int(step), int(wp), repr(float(x * scale)), repr(float(y * scale))])
        written.append(path)
    return written


# --- bags ------------------------------------------------------------------------------------
def _rosbags() -> Any:
    try:
        import rosbags.rosbag2
        import rosbags.typesys
    except ImportError:  # pragma: no cover - the extra is installed in CI
        raise TetherswarmError(
            "ROS 2 bags need the 'ros' extra: pip install 'tetherswarm[ros]'"
        ) from None
    return rosbags


def _typestore() -> Any:
    rb = _rosbags()
    return rb.typesys.get_typestore(rb.typesys.Stores.ROS2_HUMBLE)


def yaw_along(points: FloatArray) -> FloatArray:
    """Heading of travel at each point: toward the next one (the last keeps the previous).

    >>> yaw_along(np.array([[0.0, 0.0], [0.0, 1.0], [1.0, 1.0]])).round(4).tolist()
    [1.5708, 0.0, 0.0]
    """
    n = len(points)
    yaw = np.zeros(n)
    for k in range(n):
        j = min(k + 1, n - 1)
        i = j - 1 if j == k else k
        d = points[j] - points[i] if n > 1 else np.zeros(2)
        yaw[k] = math.atan2(d[1], d[0]) if np.any(d) else (yaw[k - 1] if k else 0.0)
    return yaw


class _Msgs:
    """Builders of the ROS messages used, on one typestore."""

    def __init__(self) -> None:
        self.ts = _typestore()
        t = self.ts.types
        self.Time = t["builtin_interfaces/msg/Time"]
        self.Header = t["std_msgs/msg/Header"]
        self.Point = t["geometry_msgs/msg/Point"]
        self.Quaternion = t["geometry_msgs/msg/Quaternion"]
        self.Pose = t["geometry_msgs/msg/Pose"]
        self.PoseStamped = t["geometry_msgs/msg/PoseStamped"]
        self.PoseArray = t["geometry_msgs/msg/PoseArray"]
        self.Path = t["nav_msgs/msg/Path"]

    def header(self, ns: int) -> Any:
        return self.Header(stamp=self.Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id=FRAME_ID)

    def pose(self, x_mm: float, y_mm: float, yaw: float) -> Any:
        return self.Pose(
            position=self.Point(x=float(x_mm) * 1e-3, y=float(y_mm) * 1e-3, z=0.0),
            orientation=self.Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)),
        )

    def pose_array(self, ns: int, X: FloatArray) -> Any:
        yaw = X[:, 2] if X.shape[1] > 2 else np.zeros(len(X))
        poses = [self.pose(x, y, th) for (x, y), th in zip(X[:, :2], yaw, strict=True)]
        return self.PoseArray(header=self.header(ns), poses=poses)

    def path(self, ns: int, p: FloatArray) -> Any:
        yaw = yaw_along(p)
        poses = [
            self.PoseStamped(header=self.header(ns), pose=self.pose(x, y, th))
            for (x, y), th in zip(p, yaw, strict=True)
        ]
        return self.Path(header=self.header(ns), poses=poses)


def _write_bag(out: Path, messages: Iterator[tuple[str, str, int, Any]], ts: Any) -> Path:
    rb = _rosbags()
    if out.exists():
        raise TetherswarmError(f"{out} exists; a bag is never overwritten (remove it first)")
    out.parent.mkdir(parents=True, exist_ok=True)
    connections: dict[str, Any] = {}
    with rb.rosbag2.Writer(out, version=9, storage_plugin=rb.rosbag2.StoragePlugin.MCAP) as w:
        for topic, msgtype, ns, msg in messages:
            if topic not in connections:
                connections[topic] = w.add_connection(topic, msgtype, typestore=ts)
            w.write(connections[topic], ns, ts.serialize_cdr(msg, msgtype))
    return out


def write_plan_bag(plan: Plan, out: str | os.PathLike[str]) -> Path:
    """Write the plan as a ROS 2 bag directory ``out`` (MCAP; see the module notes)."""
    m = _Msgs()

    def messages() -> Iterator[tuple[str, str, int, Any]]:
        for name, rows in member_paths(plan).items():
            yield f"/tetherswarm/{name}/path", "nav_msgs/msg/Path", 0, m.path(0, rows[:, 2:4])
        for t, h in enumerate(plan.tethers):
            ns = t * 10**9
            yield "/tetherswarm/tether_nodes", "geometry_msgs/msg/PoseArray", ns, m.pose_array(
                ns, np.asarray(h.p_GN, dtype=float).reshape(-1, 2)
            )

    return _write_bag(Path(out), messages(), m.ts)


def write_run_bag(result: Any, out: str | os.PathLike[str]) -> Path:
    """Write a run (a :class:`~tetherswarm.experiments.single_run.RunResult`) as a bag.

    True poses at every recorded frame, the belief after each localization (stamped at the
    frame it followed) and the desired robot positions per configuration (stamped ``i`` s).
    """
    m = _Msgs()
    period = int(FRAME_PERIOD_S * 1e9)

    def messages() -> Iterator[tuple[str, str, int, Any]]:
        for i, c in enumerate(result.configurations):
            ns = (i + 1) * 10**9
            yield "/tetherswarm/desired/robots", "geometry_msgs/msg/PoseArray", ns, m.pose_array(
                ns, np.asarray(c.p_GR_des, dtype=float)
            )
        for k, (_, _, X) in enumerate(result.frames):
            yield "/tetherswarm/true/poses", "geometry_msgs/msg/PoseArray", k * period, (
                m.pose_array(k * period, np.asarray(X, dtype=float))
            )
        for f, _, _, X in result.estimates:
            ns = max(0, int(f)) * period
            yield "/tetherswarm/estimate/robots", "geometry_msgs/msg/PoseArray", ns, (
                m.pose_array(ns, np.asarray(X, dtype=float))
            )

    return _write_bag(Path(out), messages(), m.ts)


def read_bag(path: str | os.PathLike[str]) -> list[tuple[str, int, Any]]:
    """Every message of a bag as ``(topic, timestamp ns, message)``, in time order."""
    rb = _rosbags()
    ts = _typestore()
    with rb.rosbag2.Reader(path) as reader:
        return [
            (c.topic, t, ts.deserialize_cdr(raw, c.msgtype))
            for c, t, raw in reader.messages()
        ]


def poses_xy_yaw(poses: Sequence[Any]) -> FloatArray:
    """``(n, 3)`` array ``[x_m, y_m, yaw]`` of ``geometry_msgs/Pose`` (or ``PoseStamped``)."""
    rows = []
    for p in poses:
        pose = getattr(p, "pose", p)
        q = pose.orientation
        rows.append((pose.position.x, pose.position.y, 2.0 * math.atan2(q.z, q.w)))
    return np.array(rows, dtype=float).reshape(-1, 3)
