"""The numbers the README and docs/REPRODUCTION.md quote equal the committed records they
come from (docs/reproduction/*.summary.json, docs/images/demo.json, docs/IRSIM.md).

Each check rebuilds the quoted text from the record and looks for it in the document: editing
a quoted number (or re-running a study without updating the text) fails the test.
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
REPRODUCTION = (ROOT / "docs" / "REPRODUCTION.md").read_text()


def _summary(name: str) -> dict:
    return json.loads((ROOT / "docs" / "reproduction" / f"{name}.summary.json").read_text())


def _row(summary: dict, strategy: str, metric: str, configuration: int | None) -> dict:
    (row,) = [r for r in summary["rows"] if (r["strategy"], r["metric"], r["configuration"])
              == (strategy, metric, configuration)]  # fmt: skip
    return row


def _ci(r: dict, digits: int = 1) -> str:
    lo, hi = r["ci99"]
    return f"{r['mean']:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def _lines(text: str) -> set[str]:
    return {line.strip() for line in text.splitlines()}


def fig11_table_rows() -> list[str]:
    paper, joint = _summary("fig11"), _summary("fig11-joint")
    rows = []
    for i in range(1, 9):
        cells = [
            str(i),
            _ci(_row(paper, "open_loop", "e_m", i)),
            _ci(_row(paper, "tether", "e_m_initial", i)),
            _ci(_row(paper, "tether", "e_m", i)),
            f"{_row(paper, 'tether', 'e_l', i)['mean']:.1f}",
            _ci(_row(joint, "tether", "e_m", i)),
            f"{_row(joint, 'tether', 'e_l', i)['mean']:.1f}",
            f"{_row(paper, 'tether', 'sensors_used', i)['mean']:.0f}",
        ]
        rows.append("| " + " | ".join(cells) + " |")
    return rows


def _rms(summary: dict, strategy: str, metric: str, configuration: int) -> float:
    (value,) = [r["value"] for r in summary["rms"] if (r["strategy"], r["metric"],
                r["configuration"]) == (strategy, metric, configuration)]  # fmt: skip
    return value


def fig8_table_rows() -> list[str]:
    rows = []
    for name, label in (("fig8", "`paper`"), ("fig8-joint", "`joint`")):
        s = _summary(name)
        cells = [f"true e_m1 [mm], {label} est., mean [99 % CI]"]
        cells += [_ci(_row(s, "tether", f"e_m_step{k}", 1)) for k in range(6)]
        cells.append(_ci(_row(s, "tether", "e_l", 1)))
        rows.append("| " + " | ".join(cells) + " |")
    return rows


def fig16_table_rows() -> list[str]:
    paper, joint = _summary("fig16"), _summary("fig16-joint")
    configurations = sorted({r["configuration"] for r in paper["rows"]} - {None})
    rows = []
    for i in configurations:
        sensors = [f"{_row(paper, s, 'sensors_used', i)['mean']:.0f}" for s in ("static", "tether")]
        cells = [str(i), " / ".join(sensors)]
        cells += [_ci(_row(s, v, "e_m", i)) for s in (paper, joint) for v in ("static", "tether")]
        rows.append("| " + " | ".join(cells) + " |")
    medians = []
    for s in (paper, joint):
        by_c = {d["configuration"]: d for d in s["paired"] if "configuration" in d}
        for key in ("median_a", "median_b"):
            medians.append(" / ".join(f"{by_c[i][key]:.2f}" for i in configurations))
    head = " / ".join(f"C{i}" for i in configurations)
    rows.append(f"| median at {head} | | " + " | ".join(medians) + " |")
    return rows


def a1_length_table_rows() -> list[str]:
    s = _summary("a1-length")
    rows = []
    for node in range(1, 6):
        crb = _rms(s, "crlb", "crlb_rms", node)
        ratios = [_rms(s, e, "e_l_rms", node) / crb for e in ("paper", "joint")]
        cells = [
            f"{node} ({_row(s, 'paper', 'distance', node)['mean']:.0f} mm)",
            _ci(_row(s, "paper", "e_l", node)),
            _ci(_row(s, "joint", "e_l", node)),
            f"{crb:.1f}",
            ", ".join(f"{q:.2f}" for q in ratios),
            f"{_row(s, 'dead_reckoning', 'e_l', node)['mean']:.1f}",
        ]
        rows.append("| " + " | ".join(cells) + " |")
    return rows


def a1_landmark_table_rows() -> list[str]:
    s = _summary("a1-landmark")
    points = ("L0", "L1", "L2", "L3")
    rows = []
    for node in (1, 3, 5):
        cells = [str(node)]
        for kind, metric in (("paper", "e_l"), ("joint", "e_l"), ("crlb", "crlb")):
            means = [_row(s, f"{kind}:{p}", metric, node)["mean"] for p in points]
            cells.append(" / ".join(f"{m:.1f}" for m in means))
        rows.append("| " + " | ".join(cells) + " |")
    delta = s["delta"]
    for kind, label in (("paper", "δ, `paper` estimator"), ("joint", "δ, `joint` estimator"),
                        ("crlb", "δ, Cramér–Rao bound")):  # fmt: skip
        rows.append(f"| {label} | " + " | ".join(f"{delta[kind][p]:.4f}" for p in points) + " |")
    return rows


def a1_nodes_table_rows() -> list[str]:
    s = _summary("a1-nodes")
    nodes = sorted({r["configuration"] for r in s["rows"] if r["strategy"] == "paper"})
    tip = {e: [_row(s, e, "e_l_tip", n)["mean"] for n in nodes] for e in ("paper", "joint")}
    crb = [_row(s, "crlb", "crlb", n)["mean"] for n in nodes]
    ratios = [", ".join(f"{_rms(s, e, 'e_l_tip_rms', n) / _rms(s, 'crlb', 'crlb_rms', n):.2f}"
                        for e in ("paper", "joint")) for n in nodes]  # fmt: skip
    connected = [f"{100 * _row(s, 'tether', 'connected', n)['mean']:.0f} %" for n in nodes]

    def line(label: str, cells: list[str]) -> str:
        return f"| {label} | " + " | ".join(cells) + " |"

    return [
        line("n_N", [str(n) for n in nodes]),
        line("`paper` tip e_l [mm]", [f"{v:.1f}" for v in tip["paper"]]),
        line("`joint` tip e_l [mm]", [f"{v:.1f}" for v in tip["joint"]]),
        line("CRB (mean over trials) [mm]", [f"{v:.1f}" for v in crb]),
        line("RMS error / CRB: `paper`, `joint`", ratios),
        line("chain connected", connected),
    ]


def _p(value: float) -> str:
    """A p-value as the tables print it: two significant digits, 'p < 0.001' below that."""
    return "p < 0.001" if value < 1e-3 else f"p = {value:.2g}"


def faults_table_rows() -> list[str]:
    s = _summary("faults")
    rows = []
    for kind, cells in s["faults"].items():
        w, wo, paired = cells["with"], cells["without"], cells["paired"]
        ok, err = paired["success"], paired["e_m_mean"]
        line = [
            kind,
            f"{100 * w['success']['mean']:.0f} % / {100 * wo['success']['mean']:.0f} %",
            f"{ok['only_with']} / {ok['only_without']} ({_p(ok['mcnemar_exact_p'])})",
            _ci(w["e_m_mean"]),
            _ci(wo["e_m_mean"]),
            f"{err['median_a']:.1f} / {err['median_b']:.1f}; {_p(err.get('wilcoxon_p', 1.0))}",
            f"{w['replans']['mean']:.2f}",
            f"{w['aborted']['mean'] * w['aborted']['n']:.0f} / "
            f"{wo['aborted']['mean'] * wo['aborted']['n']:.0f}",
        ]
        rows.append("| " + " | ".join(line) + " |")
    return rows


TABLES = {
    "fig8": fig8_table_rows,
    "fig11": fig11_table_rows,
    "fig16": fig16_table_rows,
    "a1-length": a1_length_table_rows,
    "a1-landmark": a1_landmark_table_rows,
    "a1-nodes": a1_nodes_table_rows,
    "faults": faults_table_rows,
}


@pytest.mark.parametrize("name", sorted(TABLES))
def test_reproduction_tables_are_the_committed_summaries(name: str) -> None:
    missing = [row for row in TABLES[name]() if row not in _lines(REPRODUCTION)]
    assert not missing, f"docs/REPRODUCTION.md: {name} rows not as in its summary: {missing}"


@pytest.mark.parametrize("row", fig11_table_rows())
def test_reproduction_fig11_table_is_the_committed_summary(row: str) -> None:
    assert row in _lines(REPRODUCTION)


def test_reproduction_table1_rows_are_the_committed_summary() -> None:
    t = _summary("table1")["table1"]
    names = {"open_loop": "open loop", "tether:paper": "closed loop, `paper` estimator",
             "tether:joint": "closed loop, `joint` estimator"}  # fmt: skip
    for key, label in names.items():
        r, p = t[key], t[key]["paper"]
        ours = f"{r['mean']:.3f} | {r['std']:.3f} | [{r['ci99'][0]:.3f}, {r['ci99'][1]:.3f}]"
        paper = f"{p['mean']:.3f} | {p['std']:.3f} | [{p['ci99'][0]:.3f}, {p['ci99'][1]:.3f}]"
        frac = r.get("tether_connected_fraction")
        tail = "–" if frac is None else f"{100 * frac:.1f} %"
        assert f"| {label} | {ours} | {paper} | {tail} |" in _lines(REPRODUCTION), key


def test_readme_quotes_the_fig11_range_of_the_committed_summary() -> None:
    s = _summary("fig11")
    tether = [_row(s, "tether", "e_m", i)["mean"] for i in range(1, 9)]
    open_loop = [_row(s, "open_loop", "e_m", i)["mean"] for i in range(1, 9)]
    quote = (f"the tether's corrected error is {min(tether):.1f}–{max(tether):.1f} mm at C1–C8 "
             f"against open loop's {min(open_loop):.0f}–{max(open_loop):.0f} mm")  # fmt: skip
    assert quote in " ".join(README.split())


def test_readme_demo_captions_are_what_the_demo_printed() -> None:
    demo = json.loads((ROOT / "docs" / "images" / "demo.json").read_text())
    text = " ".join(README.split())
    tether, open_loop, static = demo["tether"], demo["open-loop"], demo["static"]
    inchworm = demo["inchworm"]
    assert f"the inchworm baseline, also in the demo, ends at {inchworm['e_m_final'][-1]:.1f} mm" in text
    assert (f"open loop grows to {open_loop['e_m_final'][-1]:.0f} mm, the tether strategy ends "
            f"at {tether['e_m_final'][-1]:.1f} mm") in text  # fmt: skip
    assert (f"seed {tether['seed']};" in text and
            f"On it the tether ({tether['sensors_used']} sensors) ends at "
            f"{tether['e_m_final'][-1]:.1f} mm and the static-sensor baseline "
            f"({static['sensors_used']} sensors) at {static['e_m_final'][-1]:.1f} mm") in text


def _irsim_table(text: str) -> list[str]:
    start = text.index("| C | open loop, IR-SIM |")
    return re.findall(r"^\|.*\|$", text[start:].split("\n\n")[0], flags=re.MULTILINE)


def test_readme_irsim_table_is_docs_irsim() -> None:
    irsim = (ROOT / "docs" / "IRSIM.md").read_text()
    assert _irsim_table(README) == _irsim_table(irsim) and len(_irsim_table(irsim)) == 11


def _bump_last_digit(text: str, quote: str) -> str:
    """``text`` with the last digit of ``quote`` changed (by one) where it is quoted."""
    k = max(j for j, ch in enumerate(quote) if ch.isdigit())
    edited = quote[:k] + str((int(quote[k]) + 1) % 10) + quote[k + 1:]
    assert quote in text
    return text.replace(quote, edited)


@pytest.mark.parametrize("k", [0, 7])
def test_an_edited_table_cell_is_caught(k: int) -> None:
    row = fig11_table_rows()[k]
    edited = _bump_last_digit(REPRODUCTION, row)
    assert row in _lines(REPRODUCTION) and row not in _lines(edited)


def test_an_edited_readme_range_is_caught(monkeypatch) -> None:
    quote = "1.5–5.3 mm at C1–C8"
    monkeypatch.setattr(sys.modules[__name__], "README", _bump_last_digit(README, quote))
    with pytest.raises(AssertionError):
        test_readme_quotes_the_fig11_range_of_the_committed_summary()


if __name__ == "__main__":
    # `python tests/test_doc_numbers.py [NAME ...]` prints the tables as REPRODUCTION.md must
    # quote them, from the committed summaries (after a study is re-run).
    for name in sys.argv[1:] or sorted(TABLES):
        print(f"## {name}", *TABLES[name](), "", sep="\n")
