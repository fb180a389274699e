"""The SwarmIO data types: roster numbering, command validation, measurement subsets."""

from __future__ import annotations

import numpy as np
import pytest

from tetherswarm.interface.swarm_io import Commands, Measurements, Roster


def test_roster_numbering_is_a_partition() -> None:
    r = Roster(n_robots=4, n_sensors=3)
    members = np.concatenate([[0], r.robots, r.sensors])
    assert np.array_equal(members, np.arange(r.n_members))
    assert [r.name(m) for m in members] == ["L0", "R1", "R2", "R3", "R4", "S1", "S2", "S3"]
    assert [r.sensor_member(k) for k in range(3)] == r.sensors.tolist()


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(members=[1, 2], turn=[0.0], distance=[1.0, 2.0]),
         "Commands: members, turn, distance and guards must have equal length"),
        (dict(members=[1, 1], turn=[0.0, 0.0], distance=[1.0, 2.0]),
         "Commands: a member is commanded twice"),
        (dict(members=[1], turn=[0.0], distance=[-1.0]), "Commands: distances must be >= 0"),
        (dict(members=[1, 2], turn=[0.0, 0.0], distance=[1.0, 2.0], guard_member=[0],
              guard_distance=[5.0]),
         "Commands: members, turn, distance and guards must have equal length"),
    ],
)  # fmt: skip
def test_commands_are_validated(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError) as info:
        Commands(**kwargs)
    assert str(info.value) == message


def test_commands_default_to_unguarded() -> None:
    c = Commands([3, 1], [0.1, 0.2], [5.0, 6.0])
    assert len(c) == 2
    assert c.guard_member.tolist() == [-1, -1]
    assert np.all(np.isinf(c.guard_distance))
    assert len(Commands.empty()) == 0


def test_measurements_involving_keeps_readings_within_the_subset() -> None:
    z = Measurements.from_arrays(
        observer=[0, 1, 2, 3, 5], target=[1, 0, 3, 5, 2], distance=[1, 2, 3, 4, 5],
        bearing=[0.1, 0.2, 0.3, 0.4, 0.5], lm_observer=[1, 3, 7], lm_index=[0, 1, 0],
        lm_distance=[10, 20, 30], lm_bearing=[0.0, 0.1, 0.2],
    )  # fmt: skip
    sub = z.involving([0, 1, 3, 5, 9])
    assert sub.observer.tolist() == [0, 1, 3]
    assert sub.target.tolist() == [1, 0, 5]
    assert sub.distance.tolist() == [1, 2, 4]
    assert sub.lm_observer.tolist() == [1, 3] and sub.lm_index.tolist() == [0, 1]
    assert len(sub) == 5
    assert len(z.involving([])) == 0


@pytest.mark.parametrize(
    "name",
    ["HOME", "Commands", "Executed", "Measurements", "Roster", "SwarmIO", "FloatArray", "IntArray"],
)
def test_the_old_location_still_gives_the_same_objects_with_a_warning(name: str) -> None:
    import tetherswarm.control.interfaces as old
    import tetherswarm.interface.swarm_io as new

    with pytest.warns(DeprecationWarning, match=f"control.interfaces.{name} moved to"):
        obj = getattr(old, name)
    assert obj is getattr(new, name)


def test_the_old_location_warns_on_from_import_and_rejects_unknown_names() -> None:
    with pytest.warns(DeprecationWarning, match="moved to tetherswarm.interface.swarm_io.Roster"):
        from tetherswarm.control.interfaces import Roster as OldRoster
    assert OldRoster is Roster
    import tetherswarm.control.interfaces as old

    with pytest.raises(AttributeError, match="has no attribute 'Nothing'"):
        old.Nothing  # noqa: B018
