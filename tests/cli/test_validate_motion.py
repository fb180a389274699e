"""``validate`` reports, per transfer between configurations, routed against straight length."""

from __future__ import annotations

import pytest

from tetherswarm.cli import main


def test_validate_names_the_transfer_a_known_box_lengthens(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["validate", "fig11_box"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    # C3 (660, 0) -> C4 (1000, 0) around the box (x 755..905, |y| <= 75) inflated by 10 mm:
    # two diagonals of hypot(85, 85) and 170 mm along its top, 410.4 mm.
    assert "C3→C4: 340 mm straight, 410 mm routed; the others straight" in out


def test_validate_says_when_every_transfer_is_straight(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["validate", "u_thin_arms"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "all 4 straight (centroid legs clear of the known obstacles)" in out


def test_validate_refuses_a_robot_whose_body_lies_in_a_known_obstacle(
    tmp_path: pytest.TempPathFactory,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv("COLUMNS", "400")  # one line per message
    path = tmp_path / "body.yaml"  # type: ignore[operator]
    path.write_text(
        "name: body\n"
        "world:\n"
        "  bounds: [-500, -500, 800, 500]\n"
        "  obstacles:\n"
        "    - {name: box, vertices: [[150, -75], [300, -75], [300, 75], [150, 75]]}\n"
        "swarm: {n_robots: 2, body_radius: BODY}\n"
        "path:\n"
        "  configurations:\n"
        "    - {centroid: [0, 0], robots: [[-20, 0], [20, 0]]}\n"
        "    - {centroid: [115, 200], robots: [[-20, 0], [20, 0]]}\n"
        "    - {centroid: [120, 0], robots: [[-20, 0], [20, 0]]}\n"
        "sensors: {n_sensors: 2}\n".replace("BODY", "5")
    )
    assert main(["validate", str(path)]) == 0  # the robot at (140, 0) is 10 mm from the box
    capsys.readouterr()
    path.write_text(path.read_text().replace("body_radius: 5", "body_radius: 12"))
    assert main(["validate", str(path)]) == 2
    err = " ".join(capsys.readouterr().err.split())
    assert (
        "path.configurations[2].robots[1]: position [140.0, 0.0] in G is 10 mm from "
        "world.obstacles[0]: the robot's body (swarm.body_radius 12 mm) lies in it"
    ) in err
    assert "configurations[1]" not in err


def test_plan_plot_draws_what_it_could_plan_when_it_refuses(
    tmp_path: pytest.TempPathFactory, capsys: pytest.CaptureFixture[str]
) -> None:
    png = tmp_path / "refused.png"  # type: ignore[operator]
    args = ["plan", "u_thin_arms", "--set", "sensors.n_sensors=12", "--plot", str(png)]
    assert main(args) == 2  # the C4 tether needs 13 sensors
    err = " ".join(capsys.readouterr().err.split())
    assert "configuration C4: best connectivity point L0 needs 13 sensors, 12 available" in err
    assert "(what could be planned; C4 refused)" in err
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
