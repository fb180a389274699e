"""Table I throughput: trials per second serially and with 2 worker processes, and the speed-up.

A Table I trial is one random PTP path run three times: the open-loop baseline and the
tether strategy with each estimator (``paper``, ``joint``). Printed, not asserted.

    python benchmarks/bench_table1.py [--runs 20] [--estimator paper|joint]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from tetherswarm.experiments.monte_carlo import StudyOptions, run_study


def measure(runs: int, jobs: int, estimator: str | None, store: Path) -> tuple[float, float]:
    options = StudyOptions(runs=runs, seed=2022, estimator=estimator)
    t0 = time.perf_counter()
    result = run_study("table1", options, store=store, jobs=jobs, progress=False)
    seconds = time.perf_counter() - t0
    assert result.computed == runs
    return seconds, runs / seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=20)
    parser.add_argument("--estimator", choices=("paper", "joint"), default=None)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        results = {}
        for jobs in (1, 2):
            seconds, rate = measure(args.runs, jobs, args.estimator, Path(tmp) / f"j{jobs}.sqlite")
            results[jobs] = rate
            print(f"jobs={jobs}: {args.runs} trials in {seconds:.1f} s = {rate:.3f} trials/s "
                  "(wall clock, worker start-up included)")
    print(f"speed-up with 2 jobs: {results[2] / results[1]:.2f}x")


if __name__ == "__main__":
    main()
