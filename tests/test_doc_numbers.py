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
    quote = "1.5–10.1 mm at C1–C8"
    monkeypatch.setattr(sys.modules[__name__], "README", _bump_last_digit(README, quote))
    with pytest.raises(AssertionError):
        test_readme_quotes_the_fig11_range_of_the_committed_summary()
