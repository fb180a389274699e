"""``result.json`` and its sidecars: a scored run on disk, and read back (docs/RESULT_FORMAT.md).

A run is written as three files side by side, so that ``result.json`` stays small however many
robots there are:

- ``NAME.json``: the scores, events, the true world and the file names of the two others;
- ``NAME.npz``: every array (desired, true and estimated positions per configuration; with
  frames, the true poses of all members at every motion sample and the controller's belief
  after each localization), readable with ``numpy.load`` or any NPY reader;
- ``NAME.plan.json``: the plan executed (tether strategy), in the ``plan.json`` format.

:func:`read_result` rebuilds from them a :class:`~tetherswarm.experiments.single_run.RunResult`
that the plotting functions draw exactly as they drew the original.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from tetherswarm.control.log import Event, RunLog
from tetherswarm.errors import TetherswarmError
from tetherswarm.experiments.single_run import ConfigurationResult, RunResult
from tetherswarm.interface.swarm_io import Roster
from tetherswarm.planning.serialize import (
    plan_from_dict,
    plan_to_dict,
    world_from_dict,
    world_to_dict,
)

#: Identifies the format of ``result.json`` and its version (1: no ``format`` key, arrays
#: inline, no world).
FORMAT = "tetherswarm.result/2"

#: Keys of a run's ``integrity`` section that :meth:`RunResult.to_dict` derives from the
#: events and the log (the others are its ``scoring``).
_RUN_INTEGRITY = frozenset({"clean", "unresolved", "abandoned"})

#: Per-configuration arrays moved from ``result.json`` into the ``.npz`` sidecar.
ARRAYS = ("p_GR_des", "p_GR_true", "p_GR_est", "p_GS_true")


def sidecars(path: str | os.PathLike[str]) -> tuple[Path, Path]:
    """Return the array and plan sidecars of ``path``: ``NAME.npz`` and ``NAME.plan.json``."""
    p = Path(path)
    return p.with_suffix(".npz"), p.with_suffix(".plan.json")


def result_document(result: RunResult, arrays: str, plan: str | None) -> dict[str, Any]:
    """Return the ``result.json`` content: :meth:`RunResult.to_dict` less arrays and plan."""
    d = result.to_dict()
    for c in d["configurations"]:
        for key in ARRAYS:
            c.pop(key)
    d["plan"] = plan
    for r in d["replans"]:
        r.pop("plan")  # the re-plans' summaries stay; their plans are not written
    return {
        "format": FORMAT,
        **d,
        "world": world_to_dict(result.world),
        "arrays": arrays,
        "frames": len(result.frames),
    }


def write_result(result: RunResult, path: str | os.PathLike[str]) -> list[Path]:
    """Write ``path`` (``result.json``), its ``.npz`` and (with a plan) ``.plan.json``."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    npz, plan_path = sidecars(p)
    n_R = result.roster.n_robots
    arrays: dict[str, Any] = {
        key: np.array([getattr(c, key) for c in result.configurations], dtype=float).reshape(
            len(result.configurations), -1, 2
        )
        for key in ARRAYS
    }
    arrays["frames_stage"] = np.array([f[0] for f in result.frames], dtype=str)
    arrays["frames_configuration"] = np.array([f[1] for f in result.frames], dtype=int)
    arrays["frames_X_GM"] = np.array(
        [f[2] for f in result.frames], dtype=float
    ).reshape(len(result.frames), result.roster.n_members, 3)
    arrays["estimates_frame"] = np.array([e[0] for e in result.estimates], dtype=int)
    arrays["estimates_configuration"] = np.array([e[1] for e in result.estimates], dtype=int)
    arrays["estimates_stage"] = np.array([e[2] for e in result.estimates], dtype=str)
    arrays["estimates_X_GR"] = np.array([e[3] for e in result.estimates], dtype=float).reshape(
        len(result.estimates), n_R, 3
    )
    np.savez_compressed(npz, **arrays)
    written = [p, npz]
    plan_name = None
    if result.plan is not None:
        plan_path.write_text(json.dumps(plan_to_dict(result.plan), indent=1, allow_nan=False))
        plan_name = plan_path.name
        written.append(plan_path)
    doc = result_document(result, npz.name, plan_name)
    p.write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n")
    return written


def read_result(path: str | os.PathLike[str]) -> RunResult:
    """Read a ``result.json`` written by :func:`write_result`, with its sidecars.

    The controller's log and the re-plans are not part of the files: the result's ``log``
    holds only the events and the abandoned robots (so :attr:`RunResult.unresolved` and the
    run's ``integrity`` section are as written), and ``replans`` is ``()``. The integrity
    summary per configuration (``bound95``, ``integrity``, ``contacts``) and per run
    (``scoring``, ``contacts``) are read back.

    Raises
    ------
    TetherswarmError
        Not a result of this format (the message says how to re-create one), or a sidecar
        is missing.
    """
    p = Path(path)
    try:
        d = json.loads(p.read_text())
    except (OSError, ValueError) as exc:
        raise TetherswarmError(f"{p}: cannot read a result ({exc})") from None
    if not isinstance(d, dict) or "format" not in d:
        raise TetherswarmError(
            f"{p}: a result.json of format 1 (no 'format' key, before tetherswarm 0.2) or "
            f"not a result; re-create it with the same `tetherswarm run` command (a run is "
            f"reproducible from its scenario and seed)"
        )
    if d["format"] != FORMAT:
        raise TetherswarmError(f"{p}: format {d['format']!r}; this tetherswarm reads {FORMAT!r}")
    npz = p.parent / d["arrays"]
    if not npz.exists():
        raise TetherswarmError(f"{p}: its arrays sidecar {npz} is missing")
    with np.load(npz) as a:
        arrays = {k: a[k] for k in a.files}
    configurations = tuple(
        ConfigurationResult(
            index=int(c["index"]),
            connectivity_point=c["connectivity_point"],
            e_m_initial=c["e_m_initial"],
            e_m_final=c["e_m_final"],
            e_m_hat_final=c["e_m_hat_final"],
            e_l=c["e_l"],
            corrections=int(c["corrections"]),
            connectivity_fraction=c["connectivity_fraction"],
            switch_connectivity_fraction=c["switch_connectivity_fraction"],
            tether_connected=c["tether_connected"],
            e_m_steps=tuple(c["e_m_steps"]),
            mean_travel=c["mean_travel"],
            chain=tuple(c["chain"]),
            intermediate_connectivity_point=c["intermediate_connectivity_point"],
            intermediate_chain=tuple(c["intermediate_chain"]),
            intermediate_connected=c["intermediate_connected"],
            sensor_corrections=int(c["sensor_corrections"]),
            guarded_drops=int(c["guarded_drops"]),
            **{key: arrays[key][k] for key in ARRAYS},
            bound95=np.asarray(c.get("bound95", []), dtype=float),
            integrity=dict(c.get("integrity") or {}),
            contacts_known=int(c.get("contacts", {}).get("known", 0)),
            contacts_unknown=int(c.get("contacts", {}).get("unknown", 0)),
        )
        for k, c in enumerate(d["configurations"])
    )
    plan = None
    if d["plan"] is not None:
        plan_path = p.parent / d["plan"]
        if not plan_path.exists():
            raise TetherswarmError(f"{p}: its plan sidecar {plan_path} is missing")
        plan = plan_from_dict(json.loads(plan_path.read_text()))
    frames = [
        (str(s), int(i), X)
        for s, i, X in zip(
            arrays["frames_stage"], arrays["frames_configuration"], arrays["frames_X_GM"],
            strict=True,
        )
    ]
    estimates = [
        (int(f), int(i), str(s), X)
        for f, i, s, X in zip(
            arrays["estimates_frame"], arrays["estimates_configuration"],
            arrays["estimates_stage"], arrays["estimates_X_GR"], strict=True,
        )
    ]
    roster = Roster(int(d["n_robots"]), int(d["n_sensors"]))
    events = tuple(Event(**{**e, "members": tuple(e["members"])}) for e in d["events"])
    integrity = dict(d.get("integrity") or {})
    log = RunLog(d["strategy"])
    log.events = list(events)  # the run's integrity events, resolved or not
    names = {roster.name(m): m for m in range(roster.n_members)}
    log.abandoned = [names[a] for a in integrity.get("abandoned", []) if a in names]
    contacts = d.get("contacts", {})
    return RunResult(
        scenario=d["scenario"],
        strategy=d["strategy"],
        seed=d["seed"],
        estimator=d["estimator"],
        backend=d["backend"],
        p_m=float("nan") if d["p_m"] is None else float(d["p_m"]),
        configurations=configurations,
        sensors_used=int(d["sensors_used"]),
        events=events,
        faults=tuple((f["configuration"], f["member"], f["kind"]) for f in d["faults"]),
        timings=d["timings"],
        plan=plan,
        log=log,
        world=world_from_dict(d["world"]),
        roster=roster,
        frames=frames,
        aborted=d["aborted"],
        estimates=estimates,
        scoring={k: v for k, v in integrity.items() if k not in _RUN_INTEGRITY},
        contacts_known=int(contacts.get("known", 0)),
        contacts_unknown=int(contacts.get("unknown", 0)),
    )
