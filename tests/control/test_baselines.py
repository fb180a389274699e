"""The open-loop and static-sensor baselines on the controller's machinery."""

from __future__ import annotations

import numpy as np

from tetherswarm.control.baselines import run_open_loop, run_static, static_drop_points
from tetherswarm.interface.swarm_io import Roster

from .helpers import Recorder, make_sim, packaged


def test_open_loop_dead_reckons_one_command_per_configuration() -> None:
    setup, _ = packaged("fig11")
    sim = Recorder(make_sim(setup, seed=1))
    log = run_open_loop(sim, setup.configurations, motion=setup.motion)
    assert all(kind == "execute" for kind, _, _ in sim.calls)  # never senses
    commands = sim.commands()
    assert len(commands) == len(setup.configurations) - 1
    robots = setup.roster.robots
    for i, c in enumerate(commands, start=1):
        np.testing.assert_array_equal(c.members, robots)  # sensors stay at the origin
        assert c.connectivity_point is None and c.chain == ()
        # Dead reckoning: the belief is exactly where the commands should have taken it.
        np.testing.assert_allclose(log.configuration(i).X_GR_est[:, :2],
                                   setup.configurations[i].p_GR, atol=1e-9)  # fmt: skip
    assert log.n_localize == 0 and log.sensors_used == 0


def test_static_drop_points_are_a_spacing_apart_along_the_travelled_path() -> None:
    setup, _ = packaged("fig16")
    spacing = setup.planner.spacing
    p_GD, segment = static_drop_points(setup.configurations, spacing)
    path = np.vstack([np.zeros(2)] + [c.centroid for c in setup.configurations[1:]])
    length = np.hypot(*np.diff(path, axis=0).T).sum()
    assert len(p_GD) == int(length // spacing)
    # Consecutive drop points are at most a spacing apart (exactly, on one straight leg).
    gaps = np.hypot(*np.diff(np.vstack([np.zeros(2), p_GD]), axis=0).T)
    assert np.all(gaps <= spacing + 1e-9)
    same_leg = np.concatenate([[segment[0] == 1], segment[1:] == segment[:-1]])
    np.testing.assert_allclose(gaps[same_leg], spacing)
    # Each lies on the leg of the configuration it is dropped in.
    for p, i in zip(p_GD, segment, strict=True):
        a, b = path[i - 1], path[i]
        cross = (b - a)[0] * (p - a)[1] - (b - a)[1] * (p - a)[0]
        assert abs(cross) < 1e-6 * np.hypot(*(b - a)) + 1e-9
    assert np.all(np.diff(segment) >= 0)


def test_static_sensors_are_dropped_once_and_never_move_again() -> None:
    setup, _ = packaged("fig16")
    p_GD, segment = static_drop_points(setup.configurations, setup.planner.spacing)
    roster = Roster(setup.roster.n_robots, len(p_GD))
    sim = Recorder(make_sim(setup, seed=2, roster=roster))
    log = run_static(sim, setup.configurations, setup.world.known(), motion=setup.motion,
                     sensing=setup.sensing, planner=setup.planner,
                     params=setup.controller)  # fmt: skip
    assert log.sensors_used == len(p_GD)
    dropped_in = {}
    for c in sim.commands():
        for m in c.members.tolist():
            if m in dropped_in:
                raise AssertionError(f"{roster.name(m)} moved after its drop")
        if c.stage == "initial":
            # The chain tag is the dropped sensors in drop order, back to L0.
            assert c.chain == tuple(range(roster.sensors[0], roster.sensors[0] + len(c.chain)))
            drove = set(c.members[c.distance > 0].tolist())  # not a turn in place
            for m in c.chain:
                if m in drove:
                    dropped_in.setdefault(m, c.configuration)
    expected = {int(roster.sensors[k]): int(i) for k, i in enumerate(segment)}
    assert dropped_in == expected
    # Closed loop as in the tether strategy.
    for rec in log.configurations:
        assert len(rec.e_m_hat) == rec.corrections + 1
