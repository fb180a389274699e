"""The Fig. 11 set-up run in IR-SIM: tether strategy against open loop, per configuration.

The planner, estimator and controller are the library's own, unchanged; only the robots are
different: IR-SIM differential-drive robots with IR-SIM's kinematics and motion noise
(``tetherswarm.adapters.irsim``). Each run's noise comes from one child of the scenario seed
(``SeedSequence(seed).spawn(runs)``), shared by the strategies of that run, so they face the
same IR-SIM noise stream.

Usage::

    python examples/irsim_fig11.py [--runs 10] [--also-sim]

Needs the ``irsim`` extra (``pip install -e ".[irsim]"``). A run takes a few seconds.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from tetherswarm.estimation.metrics import mean_ci
from tetherswarm.experiments.scenario import builtin_scenario_path, load_scenario
from tetherswarm.experiments.single_run import run_scenario


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10, help="seeded runs per strategy")
    ap.add_argument("--also-sim", action="store_true", help="run our simulator too, to compare")
    args = ap.parse_args()

    scenario = load_scenario(builtin_scenario_path("fig11"))
    setup = scenario.setup()
    children = np.random.SeedSequence(scenario.seed).spawn(args.runs)
    backends = ("irsim", "sim") if args.also_sim else ("irsim",)
    for backend in backends:
        initial, corrected, open_loop, p_m_t, p_m_o, connected = [], [], [], [], [], []
        t0 = time.perf_counter()
        for child in children:
            tether = run_scenario(
                setup, strategy="tether", rng=np.random.default_rng(child), backend=backend
            )
            loose = run_scenario(
                setup, strategy="open-loop", rng=np.random.default_rng(child), backend=backend
            )
            initial.append([c.e_m_initial for c in tether.configurations])
            corrected.append([c.e_m_final for c in tether.configurations])
            open_loop.append([c.e_m_final for c in loose.configurations])
            connected.append([bool(c.tether_connected) for c in tether.configurations])
            p_m_t.append(tether.p_m)
            p_m_o.append(loose.p_m)
        elapsed = time.perf_counter() - t0
        print(f"\n{scenario.name} in {backend}: {args.runs} seeded runs per strategy "
              f"({elapsed:.0f} s); motion error e_m (eq. 17) [mm], mean [99 % CI]")  # fmt: skip
        print(f"{'C':>3} {'open loop':>22} {'tether, initial':>22} {'tether, corrected':>22}"
              f" {'connected':>9}")  # fmt: skip
        for i in range(len(corrected[0])):
            cells = []
            for table in (open_loop, initial, corrected):
                m, _, lo, hi = mean_ci([row[i] for row in table])
                cells.append(f"{m:7.1f} [{lo:6.1f}, {hi:6.1f}]")
            frac = np.mean([row[i] for row in connected])
            print(f"{i + 1:>3} {cells[0]:>22} {cells[1]:>22} {cells[2]:>22} {frac:>9.0%}")
        mt, _, lot, hit = mean_ci(p_m_t)
        mo, _, loo, hio = mean_ci(p_m_o)
        print(f"p_m (eq. 19): tether {mt:.3f} [{lot:.3f}, {hit:.3f}], "
              f"open loop {mo:.3f} [{loo:.3f}, {hio:.3f}]")  # fmt: skip


if __name__ == "__main__":
    main()
