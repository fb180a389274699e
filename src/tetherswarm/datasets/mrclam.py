"""The UTIAS Multi-Robot Cooperative Localization and Mapping (MRCLAM) data set's folder format.

Leung, Halpern, Barfoot and Liu, "The UTIAS multi-robot cooperative localization and mapping
dataset", IJRR 30(8), 2011. Each of its nine runs is a folder of text files (``#`` header
lines, whitespace-separated columns, SI units), optionally gzip-compressed (``NAME.dat.gz``):

- ``Barcodes.dat``: subject, barcode (robots are subjects 1-5, landmarks 6-20);
- ``Landmark_Groundtruth.dat``: subject, x [m], y [m], x std-dev [m], y std-dev [m];
- ``RobotN_Odometry.dat``: time [s], forward velocity [m/s], angular velocity [rad/s];
- ``RobotN_Measurement.dat``: time [s], **barcode** seen, range [m], bearing [rad];
- ``RobotN_Groundtruth.dat``: time [s], x [m], y [m], orientation [rad].

:func:`read_log` turns a folder into a :class:`MrclamLog` in the project's units (mm,
radians; times in seconds from the log's start), with barcodes mapped to subjects; readings of
a barcode that is no subject's (a misread) or of the observer itself are dropped and counted.
:func:`write_log` writes the same format, so that synthetic logs with known truth
(:func:`synthesize_log`) exercise exactly the reader the real data goes through.
"""

from __future__ import annotations

import gzip
import io
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from scipy.signal import lfilter

from tetherswarm.errors import TetherswarmError
from tetherswarm.geometry.se2 import wrap_angle

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Robots are subjects 1..N_ROBOTS, landmarks the subjects after them (6..20).
N_ROBOTS = 5
#: mm per metre: the files are in metres, the project in millimetres.
MM = 1000.0

_HEADER = "# UTIAS Multi-Robot Cooperative Localization and Mapping Dataset\n"
_COLUMNS = {
    "Barcodes": ("Subject #", "Barcode #"),
    "Landmark_Groundtruth": ("Subject #", "x [m]", "y [m]", "x std-dev [m]", "y std-dev [m]"),
    "Odometry": ("Time [s]", "forward velocity [m/s]", "angular velocity[rad/s]"),
    "Measurement": ("Time [s]", "Subject #", "range [m]", "bearing [rad]"),
    "Groundtruth": ("Time [s]", "x [m]", "y [m]", "orientation [rad]"),
}


class MrclamFormatError(TetherswarmError):
    """A folder that is not a readable MRCLAM run; the message names the file (and line)."""


@dataclass(frozen=True)
class RobotLog:
    """One robot's recorded streams, in mm, rad and seconds from the log's start.

    Parameters
    ----------
    odometry : (n, 3) ndarray
        ``t [s], v [mm/s], omega [rad/s]``: velocities held from ``t`` to the next record.
    measurements : (k, 4) ndarray
        ``t [s], subject, range [mm], bearing [rad]`` (subject as a float of an integer).
    groundtruth : (m, 4) ndarray
        ``t [s], x [mm], y [mm], theta [rad]`` (the Vicon truth; only the experiment layer
        and the calibration slice may read it).
    misread : int
        Readings dropped because their barcode is no subject's (or the observer's own).
    """

    odometry: FloatArray
    measurements: FloatArray
    groundtruth: FloatArray
    misread: int = 0


@dataclass(frozen=True)
class MrclamLog:
    """One run of the data set.

    Parameters
    ----------
    name : str
        The folder's name.
    t0 : float
        Absolute time [s] of the log's start (the earliest ground-truth record).
    barcodes : dict
        subject -> barcode.
    p_GL : (15, 2) ndarray
        Landmark positions [mm], subjects ``landmark_ids``.
    landmark_ids : (15,) ndarray of int
    landmark_std : (15, 2) ndarray
        The survey's standard deviations [mm].
    robots : tuple of RobotLog
        Robots 1..5 in order.
    """

    name: str
    t0: float
    barcodes: dict[int, int]
    p_GL: FloatArray
    landmark_ids: IntArray
    landmark_std: FloatArray
    robots: tuple[RobotLog, ...] = field(default_factory=tuple)

    @property
    def t_end(self) -> float:
        """End [s] of the part every robot recorded (the earliest last record)."""
        return float(min(min(r.groundtruth[-1, 0], r.odometry[-1, 0]) for r in self.robots))

    @property
    def t_start(self) -> float:
        """Start [s] of the part every robot's ground truth covers."""
        return float(max(r.groundtruth[0, 0] for r in self.robots))


# --- reading ---------------------------------------------------------------------------------
def _find(folder: Path, stem: str) -> Path:
    for name in (f"{stem}.dat", f"{stem}.dat.gz"):
        p = folder / name
        if p.is_file():
            return p
    raise MrclamFormatError(f"{folder}: missing {stem}.dat (or {stem}.dat.gz): not a complete "
                            "MRCLAM run folder")


def _text(path: Path) -> str:
    try:
        if path.suffix == ".gz":
            with gzip.open(path, "rt", encoding="utf-8", errors="strict") as f:
                return f.read()
        return path.read_text(encoding="utf-8")
    except (OSError, EOFError, UnicodeDecodeError) as exc:
        raise MrclamFormatError(f"{path}: cannot be read ({exc})") from None


def _table(path: Path, n_cols: int) -> FloatArray:
    """Parse a data file into an ``(n, n_cols)`` float array, or say which line is wrong."""
    text = _text(path)
    try:
        with np.errstate(all="ignore"):
            a = np.loadtxt(io.StringIO(text), comments="#", ndmin=2, dtype=float)
        if a.size == 0:
            a = np.empty((0, n_cols))
        if a.shape[1] == n_cols and np.isfinite(a).all():
            return a
    except ValueError:
        pass
    for lineno, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        parts = s.split()
        if len(parts) != n_cols:
            raise MrclamFormatError(
                f"{path}, line {lineno}: expected {n_cols} columns, got {len(parts)}: {s!r}"
            )
        try:
            values = [float(p) for p in parts]
        except ValueError:
            raise MrclamFormatError(f"{path}, line {lineno}: not a number in {s!r}") from None
        if not all(np.isfinite(values)):
            raise MrclamFormatError(f"{path}, line {lineno}: non-finite value in {s!r}")
    raise MrclamFormatError(f"{path}: cannot be parsed")  # pragma: no cover - loadtxt quirk


def _data_lines(path: Path) -> list[int]:
    """Line numbers (1-based) of the data rows of ``path``."""
    return [
        i
        for i, line in enumerate(_text(path).splitlines(), start=1)
        if line.strip() and not line.strip().startswith("#")
    ]


def _check_times(path: Path, t: FloatArray) -> None:
    if t.size == 0:
        return
    bad = np.flatnonzero(np.diff(t) < 0.0)
    if bad.size:
        line = _data_lines(path)[bad[0] + 1]
        raise MrclamFormatError(
            f"{path}, line {line}: time {t[bad[0] + 1]:.3f} s goes back from {t[bad[0]]:.3f} s"
        )


def read_log(folder: str | os.PathLike[str]) -> MrclamLog:
    """Read one MRCLAM run (any of the nine) from ``folder``.

    Raises
    ------
    MrclamFormatError
        A missing file, a malformed line (named by file and line number), times that go
        back, a subject table without the 5 robots and 15 landmarks, an empty stream.
    """
    root = Path(folder)
    if not root.is_dir():
        raise MrclamFormatError(f"--data: {root} is not a directory")
    bc_path = _find(root, "Barcodes")
    bc = _table(bc_path, 2)
    barcodes = {int(s): int(b) for s, b in bc}
    n_subjects = N_ROBOTS + 15
    missing = [s for s in range(1, n_subjects + 1) if s not in barcodes]
    if missing:
        raise MrclamFormatError(f"{bc_path}: no barcode for subjects {missing}")
    lm_path = _find(root, "Landmark_Groundtruth")
    lm = _table(lm_path, 5)
    ids = lm[:, 0].astype(np.int64)
    want = np.arange(N_ROBOTS + 1, n_subjects + 1)
    if sorted(ids.tolist()) != want.tolist():
        raise MrclamFormatError(
            f"{lm_path}: expected landmarks {want[0]}..{want[-1]}, got {sorted(ids.tolist())}"
        )
    order = np.argsort(ids)
    lm = lm[order]
    to_subject = {b: s for s, b in barcodes.items()}
    raw = []
    for i in range(1, N_ROBOTS + 1):
        streams = {}
        for kind, n in (("Odometry", 3), ("Measurement", 4), ("Groundtruth", 4)):
            p = _find(root, f"Robot{i}_{kind}")
            a = _table(p, n)
            if kind != "Measurement" and len(a) < 2:
                raise MrclamFormatError(f"{p}: fewer than 2 records")
            _check_times(p, a[:, 0])
            streams[kind] = a
        raw.append((i, streams))
    t0 = float(min(s["Groundtruth"][0, 0] for _, s in raw))
    robots = []
    for i, s in raw:
        odo = s["Odometry"].copy()
        odo[:, 0] -= t0
        odo[:, 1] *= MM
        gt = s["Groundtruth"].copy()
        gt[:, 0] -= t0
        gt[:, 1:3] *= MM
        gt[:, 3] = wrap_angle(gt[:, 3])
        m = s["Measurement"]
        subject = np.array([to_subject.get(round(b), 0) for b in m[:, 1]], dtype=float)
        keep = (subject > 0) & (subject != i)
        meas = np.column_stack([m[keep, 0] - t0, subject[keep], m[keep, 2] * MM, m[keep, 3]])
        robots.append(RobotLog(odo, meas.reshape(-1, 4), gt, misread=int(np.sum(~keep))))
    return MrclamLog(
        name=root.name,
        t0=t0,
        barcodes=barcodes,
        p_GL=lm[:, 1:3] * MM,
        landmark_ids=lm[:, 0].astype(np.int64),
        landmark_std=lm[:, 3:5] * MM,
        robots=tuple(robots),
    )


# --- writing ---------------------------------------------------------------------------------
def _write(path: Path, kind: str, rows: FloatArray, fmt: list[str], compress: bool) -> None:
    cols = "    ".join(_COLUMNS[kind])
    what = kind.replace("_", " ")
    lines = [_HEADER, "# written by tetherswarm\n", f"# {what} Data Format:\n", f"# {cols}\n"]
    for r in rows:
        lines.append(" \t ".join(f % v for f, v in zip(fmt, r, strict=True)) + "\n")
    text = "".join(lines)
    if compress:
        with gzip.open(path.with_name(path.name + ".gz"), "wt", encoding="utf-8") as f:
            f.write(text)
    else:
        path.write_text(text, encoding="utf-8")


def write_log(log: MrclamLog, folder: str | os.PathLike[str], *, compress: bool = False) -> Path:
    """Write ``log`` as an MRCLAM run folder (``compress``: every file gzip-compressed).

    Measurements are written by barcode, as the data set does; times as absolute seconds
    (``log.t0`` plus the log's times), lengths in metres. Returns the folder.
    """
    root = Path(folder)
    root.mkdir(parents=True, exist_ok=True)
    subjects = sorted(log.barcodes)
    _write(root / "Barcodes.dat", "Barcodes",
           np.array([[s, log.barcodes[s]] for s in subjects], dtype=float), ["%3d", "%4d"],
           compress)
    lm = np.column_stack([log.landmark_ids, log.p_GL / MM, log.landmark_std / MM])
    _write(root / "Landmark_Groundtruth.dat", "Landmark_Groundtruth", lm,
           ["%3d", "%.8f", "%.8f", "%.8f", "%.8f"], compress)
    for i, r in enumerate(log.robots, start=1):
        odo = np.column_stack([r.odometry[:, 0] + log.t0, r.odometry[:, 1] / MM, r.odometry[:, 2]])
        _write(root / f"Robot{i}_Odometry.dat", "Odometry", odo, ["%.3f", "%.6f", "%.6f"],
               compress)
        m = r.measurements
        # A subject < 0 is the raw barcode -subject of a misread (synthetic logs only).
        bc = np.array([log.barcodes[int(s)] if s > 0 else -int(s) for s in m[:, 1]], dtype=float)
        meas = np.column_stack([m[:, 0] + log.t0, bc, m[:, 2] / MM, m[:, 3]])
        _write(root / f"Robot{i}_Measurement.dat", "Measurement", meas.reshape(-1, 4),
               ["%.3f", "%3d", "%.6f", "%.6f"], compress)
        g = r.groundtruth
        gt = np.column_stack([g[:, 0] + log.t0, g[:, 1:3] / MM, g[:, 3]])
        _write(root / f"Robot{i}_Groundtruth.dat", "Groundtruth", gt,
               ["%.3f", "%.8f", "%.8f", "%.8f"], compress)
    return root


# --- synthetic logs with known truth ---------------------------------------------------------
@dataclass(frozen=True)
class SyntheticParams:
    """A synthetic MRCLAM-like run: 5 unicycles wandering among 15 landmarks.

    The odometry logs the *commanded* velocities (as the real robots do); the truth moves with
    a turn-rate bias (first-order Gauss-Markov, ``bias_sigma`` [rad/s], ``bias_tau`` [s]),
    white turn-rate noise ``omega_sigma`` [rad/s/sqrt(Hz)] and a speed error
    ``speed_sigma`` (fraction). Readings: a camera of half field of view ``fov`` [rad] and
    range ``max_range`` [mm] every ``reading_period`` [s]; range sigma ``range_sigma0 +
    range_sigma_slope * r`` [mm], bearing sigma ``bearing_sigma`` [rad] plus a per-robot
    bias ``bearing_bias``; the range is stretched by ``1 + c2 b^2`` with ``c2 =
    range_scale_bearing`` and ``b`` the true bearing (the lens effect of the real
    cameras) and by ``1 + observer_range_scale[i]`` for observer ``i``;
    ``outlier_fraction`` of the readings get a uniform range; a ``misread_fraction`` of
    barcodes are replaced by a random barcode (a subject's or none).
    Lengths in mm, times in s.
    """

    duration: float = 200.0
    odometry_rate: float = 67.0
    groundtruth_rate: float = 100.0
    area: tuple[float, float, float, float] = (-1000.0, -4500.0, 5000.0, 4500.0)
    speed: float = 100.0
    max_turn_rate: float = 0.4
    bias_sigma: float = 0.03
    bias_tau: float = 20.0
    omega_sigma: float = 0.01
    speed_sigma: float = 0.03
    fov: float = 0.5
    max_range: float = 6000.0
    reading_period: float = 0.2
    range_sigma0: float = 30.0
    range_sigma_slope: float = 0.03
    bearing_sigma: float = 0.01
    bearing_bias: tuple[float, ...] = (0.0, 0.01, -0.01, 0.0, 0.005)
    range_scale_bearing: float = 0.0
    observer_range_scale: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)
    outlier_fraction: float = 0.02
    misread_fraction: float = 0.01


def _default_barcodes() -> dict[int, int]:
    """Return the data set's subject -> barcode table (the same in all nine runs)."""
    codes = (5, 14, 41, 32, 23, 63, 81, 7, 70, 45, 27, 18, 54, 61, 90, 36, 16, 9, 72, 25)
    return {s: b for s, b in enumerate(codes, start=1)}


def synthesize_log(params: SyntheticParams | None = None, *, rng: np.random.Generator) -> MrclamLog:
    """Draw a synthetic run with known truth, in the reader's units (:class:`SyntheticParams`)."""
    p = SyntheticParams() if params is None else params
    R = N_ROBOTS
    x0, y0, x1, y1 = p.area
    p_GL = np.column_stack([rng.uniform(x0, x1, 15), rng.uniform(y0, y1, 15)])
    fine = 0.01
    n = int(np.ceil(p.duration / fine)) + 1
    t = fine * np.arange(n)
    barcodes = _default_barcodes()
    X = np.empty((n, R, 3))
    X[0, :, 0] = rng.uniform(x0 + 500, x1 - 500, R)
    X[0, :, 1] = rng.uniform(y0 + 500, y1 - 500, R)
    X[0, :, 2] = rng.uniform(-np.pi, np.pi, R)
    # Commands: piecewise constant over 1-4 s, decided at 10 Hz; steer back inside the area
    # near its edges. The truth adds the turn-rate bias (AR(1)), white noise and speed error.
    phi = np.exp(-fine / p.bias_tau)
    drive = rng.normal(0.0, p.bias_sigma * np.sqrt(1.0 - phi**2), (n, R))
    drive[0] = rng.normal(0.0, p.bias_sigma, R)
    bias = lfilter([1.0], [1.0, -phi], drive, axis=0)
    w_noise = rng.normal(0.0, p.omega_sigma / np.sqrt(fine), (n, R))
    v_noise = rng.normal(0.0, p.speed_sigma, (n, R))
    v_cmd = np.empty((n, R))
    w_cmd = np.empty((n, R))
    next_change = np.zeros(R)
    v_now = np.zeros(R)
    w_now = np.zeros(R)
    centre = np.array([(x0 + x1) / 2, (y0 + y1) / 2])
    per = 10
    for k in range(0, n, per):
        e = min(k + per, n)
        due = t[k] >= next_change
        if due.any():
            m = int(due.sum())
            v_now[due] = p.speed * rng.choice([0.0, 0.5, 1.0], size=m, p=[0.1, 0.3, 0.6])
            w_now[due] = rng.uniform(-p.max_turn_rate, p.max_turn_rate, m)
            next_change[due] = t[k] + rng.uniform(1.0, 4.0, m)
        pos = X[k, :, :2]
        out = (pos[:, 0] < x0 + 300) | (pos[:, 0] > x1 - 300) | (pos[:, 1] < y0 + 300) | (
            pos[:, 1] > y1 - 300)
        to_c = np.arctan2(centre[1] - pos[:, 1], centre[0] - pos[:, 0])
        err = wrap_angle(to_c - X[k, :, 2])
        w_k = np.where(out, np.clip(2.0 * err, -p.max_turn_rate, p.max_turn_rate), w_now)
        v_k = np.where(out & (np.abs(err) > 1.0), 0.0, v_now)
        w_cmd[k:e], v_cmd[k:e] = w_k, v_k
        w_true = w_k + bias[k:e] + w_noise[k:e]
        v_true = v_k * (1.0 + v_noise[k:e])
        dth = np.cumsum(w_true * fine, axis=0)
        th_mid = X[k, :, 2] + dth - w_true * fine / 2.0
        steps = e - k if e < n else e - k - 1
        if steps <= 0:
            break
        xs = X[k, :, 0] + np.cumsum(v_true * fine * np.cos(th_mid), axis=0)
        ys = X[k, :, 1] + np.cumsum(v_true * fine * np.sin(th_mid), axis=0)
        X[k + 1:k + 1 + steps, :, 0] = xs[:steps]
        X[k + 1:k + 1 + steps, :, 1] = ys[:steps]
        X[k + 1:k + 1 + steps, :, 2] = X[k, :, 2] + dth[:steps]
    robots = []
    gt_idx = np.arange(0, n, max(1, round(1.0 / (p.groundtruth_rate * fine))))
    for i in range(R):
        # Odometry at ~odometry_rate with jitter: the command in force at each record.
        period = 1.0 / p.odometry_rate
        times = np.cumsum(rng.uniform(0.5 * period, 1.5 * period, int(p.duration / period) + 2))
        times = times[times < t[-1]]
        ki = np.minimum(np.rint(times / fine).astype(int), n - 1)
        odo = np.column_stack([t[ki], v_cmd[ki, i], w_cmd[ki, i]])
        gt = np.column_stack([t[gt_idx], X[gt_idx, i, :2], wrap_angle(X[gt_idx, i, 2])])
        t_read = np.arange(rng.uniform(0, p.reading_period), t[-1], p.reading_period)
        kr = np.rint(t_read / fine).astype(int)
        Xo = X[kr, i]
        subj = np.concatenate([np.delete(np.arange(1, R + 1), i), np.arange(R + 1, R + 16)])
        p_other = np.concatenate(
            [np.delete(X[kr, :, :2], i, axis=1), np.broadcast_to(p_GL, (len(kr), 15, 2))], axis=1)
        d = p_other - Xo[:, None, :2]
        r = np.hypot(d[..., 0], d[..., 1])
        be = wrap_angle(np.arctan2(d[..., 1], d[..., 0]) - Xo[:, None, 2])
        kk, jj = np.nonzero((r < p.max_range) & (np.abs(be) < p.fov) & (r > 200.0))
        r_, b_ = r[kk, jj], be[kk, jj]
        m = len(kk)
        rm = (r_ * (1.0 + p.range_scale_bearing * b_**2 + p.observer_range_scale[i])
              + rng.normal(0.0, 1.0, m) * (p.range_sigma0 + p.range_sigma_slope * r_))
        bm = b_ + p.bearing_bias[i] + rng.normal(0.0, p.bearing_sigma, m)
        outlier = rng.random(m) < p.outlier_fraction
        rm = np.where(outlier, rng.uniform(300.0, p.max_range, m), rm)
        sub = subj[jj].astype(float)
        misread = rng.random(m) < p.misread_fraction
        inv = {bb: ss for ss, bb in barcodes.items()}
        codes = rng.integers(1, 100, m)
        wrong = np.array([float(inv.get(int(c), -int(c))) for c in codes])
        sub = np.where(misread, wrong, sub)
        meas = np.column_stack([t_read[kk], sub, np.maximum(rm, 1.0), wrap_angle(bm)])
        robots.append(RobotLog(odo, meas.reshape(-1, 4), gt, misread=0))
    return MrclamLog(
        name="synthetic",
        t0=1.0e9,
        barcodes=barcodes,
        p_GL=p_GL,
        landmark_ids=np.arange(R + 1, R + 16, dtype=np.int64),
        landmark_std=np.full((15, 2), 0.1),
        robots=tuple(robots),
    )
