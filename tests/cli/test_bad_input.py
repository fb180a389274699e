"""Bad input of every kind ends in a one-line message and exit status 2, never a traceback.

Most cases run the command line in-process (``main``); files that would exhaust memory or
hang (``/dev/zero``, ``/dev/urandom``, a FIFO, huge worlds) run in one subprocess under a
2 GB address-space limit, with only a generous hang guard.
"""

from __future__ import annotations

import json
import math
import os
import resource
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tetherswarm.cli import main
from tetherswarm.experiments.scenario import load_scenario, scenario_from_data

SRC = Path(__file__).resolve().parents[2] / "src"
MEMORY_LIMIT = 2 * 1024**3
HANG_GUARD = 600  # seconds; not a timing assertion


def cli(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def paths(tmp_path: Path) -> dict[str, str]:
    file = tmp_path / "a-file"
    file.write_text("x")
    corrupt = tmp_path / "corrupt.sqlite"
    db = sqlite3.connect(corrupt)
    db.executescript("CREATE TABLE t(x); INSERT INTO t VALUES (1);")
    db.close()
    data = bytearray(corrupt.read_bytes())
    data[100:] = b"\xff" * (len(data) - 100)  # a damaged SQLite file
    corrupt.write_bytes(bytes(data))
    return {"tmp": str(tmp_path), "file": str(file), "corrupt": str(corrupt)}


S4301 = "S" + "1" * 4301

# (id, command line, a fragment the one-line message must hold)
CASES = [
    ("out-is-a-file", ["run", "fig8", "--out", "{file}"],
     "error: --out {file}: exists and is not a directory"),
    ("out-under-proc", ["run", "fig8", "--out", "/proc/tetherswarm-out"],
     "error: --out /proc/tetherswarm-out: /proc is not a place for output files"),
    ("experiment-out-is-a-file", ["experiment", "fig8", "--out", "{file}"],
     "error: --out {file}: exists and is not a directory"),
    ("plan-out-is-a-dir", ["plan", "fig8", "--out", "{tmp}"], "is a directory; give a file name"),
    ("plot-format", ["plan", "fig8", "--plot", "{tmp}/p.exe"],
     "--plot {tmp}/p.exe: unknown format 'exe'"),
    ("export-csv-dir", ["export", "{corrupt}", "--csv", "{tmp}"],
     "error: --csv {tmp}: is a directory; give a file name"),
    ("run-seed", ["run", "fig8", "--seed", "-1"], "'--seed'"),
    ("experiment-seed", ["experiment", "fig8", "--seed", "-1"], "'--seed'"),
    ("replay", ["experiment", "fig8", "--replay", "-1"], "'--replay'"),
    ("runs-huge", ["experiment", "fig8", "--runs", "99999999999999999999"], "'--runs'"),
    ("jobs-0", ["experiment", "fig8", "--jobs", "0"], "'--jobs'"),
    ("cluster", ["experiment", "fig8", "--cluster", "not a url", "--out", "{tmp}/c"],
     "error: --cluster 'not a url': not a scheduler address like tcp://host:8786"),
    ("store-corrupt", ["experiment", "fig8", "--runs", "2", "--store", "{corrupt}",
                       "--out", "{tmp}/o"], "error: store {corrupt}"),
    ("store-is-a-dir", ["experiment", "fig8", "--runs", "2", "--store", "{tmp}",
                        "--out", "{tmp}/o"], "error: store {tmp}: is not a regular file"),
    ("store-in-proc", ["experiment", "fig8", "--runs", "2", "--store", "/proc/s.sqlite",
                       "--out", "{tmp}/o"], "error: store /proc/s.sqlite: cannot write in"),
    ("var-distance-0", ["validate", "fig8", "--set", "noise.sensing.var_distance=0"],
     "noise.sensing.var_distance: must be >= 0.0001, got 0"),
    ("variance-scale", ["validate", "fig11", "--set",
                        "world.landmarks[0].variance_scale=1.0e-300"],
     "world.landmarks[0].variance_scale: must be >= 0.001, got 1e-300"),
    ("huber", ["validate", "fig8", "--set", "controller.huber_threshold=1.0e-300"],
     "controller.huber_threshold: must be >= 0.5, got 1e-300"),
    ("k-turn", ["validate", "fig8", "--set", "noise.motion.k_turn=1.0e+9"],
     "noise.motion.k_turn: must be <= 1, got 1000000000.0"),
    ("safety-factor", ["validate", "fig8", "--set", "planner.safety_factor=1.0e+9"],
     "planner.safety_factor: must be <= 10, got 1000000000.0"),
    ("sensor-name", ["validate", "fig8", "--set",
                     "events=[{{kind: sensor_failure, configuration: 1, member: " + S4301 + "}}]"],
     "events[0].member: must name a sensor like 'S3'"),
    ("n-robots-10000", ["validate", "fig11", "--set", "swarm.n_robots=10000"],
     "swarm.n_robots: 10000 robots in a random topology, more than the limit of 1000 "
     "(MAX_RANDOM_TOPOLOGY)"),
    ("sexagesimal", ["validate", "fig8", "--set", "seed=1:30"],
     "seed: expected an integer, got '1:30' (YAML 1.1 would read this as a base-60 number"),
    ("hex", ["validate", "fig8", "--set", "runs=0xA"],
     "runs: expected an integer, got '0xA' (hexadecimal, octal and binary numbers are not read"),
    ("yes", ["validate", "fig8", "--set", "controller.robust=yes"],
     "controller.robust: expected true or false, got 'yes' (YAML 1.1's yes/no/on/off are not "
     "booleans here: write true or false)"),
    ("landmark-at-home", ["validate", "fig11", "--set", "world.landmarks[0].position=[0, 0]"],
     "world.landmarks[0].position: [0.0, 0.0] is the home base L0 at (0, 0)"),
    ("unknown-scenario", ["run", "no-such-scenario", "--out", "{tmp}/u"],
     "error: no-such-scenario: no such file"),
    ("nul-in-name", ["validate", "a\0b"], "cannot be read (a NUL byte in the name)"),
    ("plan-dev-zero", ["run", "fig8", "--plan", "/dev/zero", "--out", "{tmp}/p"],
     "error: --plan /dev/zero: not a regular file"),
    ("plot-dev-zero", ["plot", "/dev/zero"], "error: /dev/zero: no such file"),
]  # fmt: skip


@pytest.mark.parametrize(("args", "fragment"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input_exits_2_with_a_located_message(
    capsys: pytest.CaptureFixture[str], paths: dict[str, str], args: list[str], fragment: str
) -> None:
    code, _, err = cli(capsys, *(a.format(**paths) for a in args))
    assert code == 2
    assert fragment.format(**paths) in err
    assert "Traceback" not in err
    # Nothing was created in the output folders of refused commands.
    assert sorted(os.listdir(paths["tmp"])) == ["a-file", "corrupt.sqlite"]


@pytest.mark.parametrize(
    ("module", "setting", "extra"),
    [("ompl", "planner.path_method=rrtstar", "ompl"), ("deap", "planner.allocation=ga", "ga")],
)
def test_a_missing_extra_is_named_with_its_install_command(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, module: str,
    setting: str, extra: str,
) -> None:  # fmt: skip
    monkeypatch.setitem(sys.modules, module, None)  # as if not installed
    code, _, err = cli(capsys, "validate", "fig8", "--set", setting)
    assert code == 2
    field, value = setting.split("=")
    install = f"(pip install 'tetherswarm[{extra}]')"
    assert f"{field}: '{value}' needs the '{extra}' extra {install}" in err


def test_set_reaches_mapping_keys(capsys: pytest.CaptureFixture[str]) -> None:
    from tetherswarm.experiments.scenario import builtin_scenario_path

    sc = load_scenario(builtin_scenario_path("fig11"), ["planner.delta_overrides.L1=0.01"])
    assert sc.planner.delta_overrides == {"L1": 0.01}
    code, _, err = cli(capsys, "validate", "fig11", "--set", "planner.delta_overrides.L1.x=1")
    assert code == 2 and "a mapping's values are numbers" in err


def test_yaml_numbers_are_exact(tmp_path: Path) -> None:
    base = (Path(SRC) / "tetherswarm" / "scenarios" / "fig8.yaml").read_text()
    f = tmp_path / "s.yaml"
    f.write_text(base.replace("seed: 8", "seed: 010") + "noise: {sensing: {var_distance: 2e0}}\n")
    sc = load_scenario(f)
    assert sc.seed == 10 and sc.noise.sensing.var_distance == 2.0  # not octal 8; 2e0 a float


def test_dry_run_checks_everything_and_computes_nothing(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    code, out, _ = cli(capsys, "experiment", "fig8", "--runs", "3", "--dry-run",
                       "--out", str(tmp_path / "o"))  # fmt: skip
    assert code == 0 and "dry run: fig8, 3 trials (seed 8); store" in out
    code, out, _ = cli(capsys, "run", "fig8", "--dry-run", "--out", str(tmp_path / "r"))
    assert code == 0 and "nothing run" in out
    assert not list(tmp_path.iterdir())


# --- fuzzing the options and --set values against the validation-only paths -----------------
NUMBERS = st.one_of(
    st.integers(min_value=-(10**25), max_value=10**25).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.sampled_from(["1:30", "0xA", "yes", "off", "1e3", "1.0e+3", "-0", "010", "", "~",
                     "[1, 2]", "{a: 1}", "'7'", "1_000", ".inf", "S1", "&a [*a]", "!!python/none"]),
    st.text(max_size=12),
)  # fmt: skip
KEYS = st.sampled_from([
    "seed", "runs", "name", "swarm.n_robots", "swarm.topology_radius", "swarm.min_spacing",
    "sensors.n_sensors", "noise.motion.k_turn", "noise.motion.sigma_turn0_deg",
    "noise.sensing.sensing_range", "noise.sensing.var_distance", "noise.sensing.dropout",
    "noise.sensing.outlier_fraction", "controller.max_error", "controller.max_corrections",
    "controller.huber_threshold", "controller.prior_floor", "controller.estimator",
    "planner.safety_factor", "planner.clearance", "planner.delta_overrides.L0",
    "planner.seed", "path.configurations[1].theta_deg", "path.configurations[1].centroid",
    "path.configurations[0].robots", "world.bounds", "world.landmarks", "world.obstacles",
    "events", "faults.sensor_failure_rate", "no.such.key", "path.configurations[9].x",
])  # fmt: skip
FUZZ = settings(max_examples=60, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture])  # fmt: skip


@FUZZ
@given(st.lists(st.tuples(KEYS, NUMBERS), min_size=1, max_size=3))
def test_fuzzed_set_values_exit_0_or_2(
    capsys: pytest.CaptureFixture[str], overrides: list[tuple[str, str]]
) -> None:
    args = ["validate", "fig8"]
    for key, value in overrides:
        args += ["--set", f"{key}={value}"]
    code, _, err = cli(capsys, *args)
    assert code in (0, 2) and "Traceback" not in err


@FUZZ
@given(
    st.sampled_from(["--runs", "--seed", "--jobs", "--replay", "--estimator", "--cluster"]),
    NUMBERS,
)
def test_fuzzed_experiment_options_exit_0_or_2(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, option: str, value: str
) -> None:
    code, _, err = cli(capsys, "experiment", "fig8", option, value, "--dry-run",
                       "--out", str(tmp_path / "o"))  # fmt: skip
    assert code in (0, 2) and "Traceback" not in err
    assert not (tmp_path / "o").exists()


@FUZZ
@given(st.sampled_from(["--seed", "--strategy", "--estimator", "--backend", "--out"]), NUMBERS)
def test_fuzzed_run_options_exit_0_or_2(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, option: str, value: str
) -> None:
    args = ["run", "fig8", option, value, "--dry-run"]
    if option != "--out":
        args += ["--out", str(tmp_path / "o")]
    code, _, err = cli(capsys, *args)
    assert code in (0, 2) and "Traceback" not in err


# --- files that would exhaust memory or hang, under a memory limit --------------------------
def _limit_memory() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))


def _world_file(tmp: Path, name: str, world: dict[str, object]) -> str:
    data = {"world": {"bounds": [-5000, -5000, 5000, 5000], **world},
            "path": {"configurations": [{"centroid": [0, 0]}, {"centroid": [250, 0]}]}}  # fmt: skip
    f = tmp / f"{name}.yaml"
    f.write_text(json.dumps(data))  # JSON is YAML
    return str(f)


def test_hostile_files_exit_2_under_a_memory_limit(tmp_path: Path) -> None:
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    n = 6283
    ring = [[3000 + 1000 * math.cos(2 * math.pi * k / n), 1000 * math.sin(2 * math.pi * k / n)]
            for k in range(n)]  # fmt: skip
    squares = [{"vertices": [[x, y], [x + 20, y], [x + 20, y + 20], [x, y + 20]]}
               for x in range(-4900, 4900, 100) for y in range(1000, 4900, 76)][:5000]  # fmt: skip
    landmarks = [{"id": f"L{k + 1}", "position": [-4900 + (k % 140) * 70, 300 + (k // 140) * 30]}
                 for k in range(20000)]  # fmt: skip
    files = {
        "/dev/zero": "/dev/zero: is not a regular file",
        "/dev/urandom": "/dev/urandom: is not a regular file",
        str(fifo): f"{fifo}: is not a regular file",
        _world_file(tmp_path, "ring", {"obstacles": [{"vertices": ring}]}):
            "world.obstacles[0].vertices: expected at most 1000 items, got 6283",
        _world_file(tmp_path, "squares", {"obstacles": squares}):
            "world.obstacles: expected at most 1000 items, got 5000",
        _world_file(tmp_path, "landmarks", {"landmarks": landmarks}):
            "world.landmarks: expected at most 1000 items, got 20000",
    }  # fmt: skip
    proc = subprocess.run(
        [sys.executable, "-m", "tetherswarm", "validate", *files],
        env={**os.environ, "PYTHONPATH": str(SRC), "MPLBACKEND": "Agg"},
        capture_output=True, text=True, timeout=HANG_GUARD, preexec_fn=_limit_memory,
    )  # fmt: skip
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    for message in files.values():
        assert message in proc.stderr
    assert f"{len(files)} of {len(files)} scenario files invalid" in proc.stderr


# --- the limits are wide enough -----------------------------------------------------------
def test_limits_admit_a_10000_robot_scenario_and_every_generated_world() -> None:
    import numpy as np

    side = 100  # a 100 x 100 grid, 20 mm apart: connected at the default 200 mm range
    grid = np.stack(np.meshgrid(np.arange(side), np.arange(side)), axis=-1).reshape(-1, 2) * 20.0
    robots = (grid - grid.mean(axis=0)).tolist()
    big = {
        "world": {"bounds": [-20000, -20000, 20000, 20000],
                  "landmarks": [{"id": "L1", "position": [9000, 0]}]},
        "swarm": {"n_robots": 10_000},
        "sensors": {"n_sensors": 100},
        "path": {"configurations": [{"centroid": [2500.0 * (i % 4), 2500.0 * (i // 4)],
                                     "robots": robots} for i in range(12)]},
    }  # fmt: skip
    sc = scenario_from_data(big)
    assert sc.swarm.n_robots == 10_000 and sc.n_configurations == 11
    from tetherswarm.experiments.scenario import MAX_FILE_BYTES

    assert len(json.dumps(big)) <= MAX_FILE_BYTES  # it fits a scenario file, too
    # Every world the random-world generator draws (up to 25 obstacles, 50 robots, 12
    # configurations) passes the limits too.
    from tetherswarm.experiments.worlds import WorldRanges, draw_geometry

    most = [0, 0, 0]
    for index in range(16):
        data, _, _ = draw_geometry(index, seed=0, ranges=WorldRanges())
        data.setdefault("sensors", {})["n_sensors"] = WorldRanges().max_sensors
        sc = scenario_from_data(data, source=f"world {index}")
        most = [max(most[0], len(sc.world.obstacles)), max(most[1], sc.swarm.n_robots),
                max(most[2], sc.n_configurations)]  # fmt: skip
    assert most[0] >= 20 and most[1] >= 40  # the family's large end was drawn
