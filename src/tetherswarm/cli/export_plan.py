"""``tetherswarm export-plan PLAN.json`` and ``export-run RESULT.json``: files for real robots.

See :mod:`tetherswarm.export.ros` for the CSV columns, topics and time stamps.
"""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from tetherswarm.cli import app, fail


class Unit(StrEnum):
    """Units of ``--unit``."""

    m = "m"
    mm = "mm"


@app.command("export-plan")
def export_plan(
    plan_file: Annotated[Path, typer.Argument(help="plan.json written by tetherswarm plan.")],
    csv_dir: Annotated[
        Path | None,
        typer.Option("--csv", help="Directory for one waypoint CSV per member (R1.csv, S1.csv)."),
    ] = None,
    bag: Annotated[
        Path | None,
        typer.Option("--bag", help="ROS 2 bag directory to create (MCAP; the 'ros' extra)."),
    ] = None,
    unit: Annotated[Unit, typer.Option("--unit", help="Unit of the CSV coordinates.")] = Unit.m,
) -> None:
    """Export a plan as per-member waypoint CSVs and/or a ROS 2 bag.

    The bag holds a nav_msgs/Path per member and a geometry_msgs/PoseArray of each tether's
    nodes, in metres.
    """
    from tetherswarm.cli.run import load_plan
    from tetherswarm.export.ros import write_plan_bag, write_waypoint_csvs

    if csv_dir is None and bag is None:
        raise fail("export-plan: pass --csv DIR and/or --bag DIR")
    if not plan_file.is_file():
        raise fail(f"{plan_file}: no such file")
    plan, _ = load_plan(plan_file)
    if csv_dir is not None:
        written = write_waypoint_csvs(plan, csv_dir, unit.value)
        typer.echo(f"wrote {len(written)} waypoint files ({unit.value}) to {csv_dir}")
    if bag is not None:
        typer.echo(f"wrote {write_plan_bag(plan, bag)}")


@app.command("export-run")
def export_run(
    result_file: Annotated[Path, typer.Argument(help="result.json written by tetherswarm run.")],
    bag: Annotated[Path, typer.Option("--bag", help="ROS 2 bag directory to create (MCAP).")],
) -> None:
    """Export a run as a ROS 2 bag (MCAP).

    True poses over time (recorded with run --animate), the belief after each localization,
    the desired positions, in metres.
    """
    from tetherswarm.experiments.result_files import read_result
    from tetherswarm.export.ros import write_run_bag

    if not result_file.is_file():
        raise fail(f"{result_file}: no such file")
    result = read_result(result_file)
    if not result.frames:
        typer.echo(
            f"note: {result_file} has no frames (run without --animate): the bag holds the "
            "desired positions and the estimates only",
            err=True,
        )
    typer.echo(f"wrote {write_run_bag(result, bag)}")
