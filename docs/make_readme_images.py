"""Regenerate the README's pictures and the numbers their captions quote.

    PYTHONPATH=src python docs/make_readme_images.py

Runs ``tetherswarm demo`` (its default scenario and seed) into a temporary folder, copies
``final-tether.png`` and ``errors.png`` to ``docs/images/demo-final-tether.png`` and
``docs/images/demo-errors.png``, and writes ``docs/images/demo.json``: per strategy the seed,
``p_m``, the corrected error at every configuration and the sensors used. The README's
captions quote that file, and ``tests/test_doc_numbers.py`` checks that they do.
"""

from __future__ import annotations

import json
import shutil
import sys
import tempfile
from pathlib import Path

from tetherswarm.cli import main as tetherswarm

IMAGES = Path(__file__).resolve().parent / "images"


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "demo"
        code = tetherswarm(["demo", "--out", str(out)])
        if code != 0:
            return code
        shutil.copyfile(out / "final-tether.png", IMAGES / "demo-final-tether.png")
        shutil.copyfile(out / "errors.png", IMAGES / "demo-errors.png")
        numbers = {}
        for strategy in ("tether", "open-loop", "static", "inchworm"):
            r = json.loads((out / f"result-{strategy}.json").read_text())
            numbers[strategy] = {
                "seed": r["seed"],
                "p_m": r["p_m"],
                "e_m_final": [c["e_m_final"] for c in r["configurations"]],
                "sensors_used": r["sensors_used"],
            }
    (IMAGES / "demo.json").write_text(json.dumps(numbers, indent=1) + "\n")
    print(f"wrote {IMAGES}/demo-final-tether.png, demo-errors.png, demo.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
