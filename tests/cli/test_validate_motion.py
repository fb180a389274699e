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
