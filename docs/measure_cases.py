"""Run the thesis cases and store what they measured, for the site's case pages.

The cases take minutes each, so the site is not built by running them: this script runs
``replearn reproduce chN`` for every case (or the ones named) and writes
``docs/cases/chN.json``: the claims with their measurements, the notes, the RMS error of
every run per trial, the replearn version and the seconds it took. ``docs/gen_pages.py``
renders those files; run this again after a change to a case or a law::

    python docs/measure_cases.py            # every case
    python docs/measure_cases.py ch4 ch5    # some
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from replearn import __version__
from replearn.cases import case, case_names
from replearn.runs.outputs import write_atomically

OUT = Path(__file__).resolve().parent / "cases"


def measure(name: str) -> dict:
    """Run case ``name`` with its defaults; the stored form of its result."""
    start = time.perf_counter()
    result = case(name)()
    seconds = time.perf_counter() - start
    return {
        "case": result.case,
        "command": f"replearn reproduce {name}",
        "replearn": __version__,
        "seconds": round(seconds, 1),
        "claims": [c.to_dict() for c in result.claims],
        "notes": list(result.notes),
        "rms_error": {n: [float(x) for x in h.series("rms_error")] for n, h in result.runs.items()},
    }


def main(argv: list[str]) -> int:
    """Measure the cases named in ``argv`` (all without one) and write their files."""
    names = argv or case_names()
    OUT.mkdir(exist_ok=True)
    for name in names:
        data = measure(name)
        text = json.dumps(data, indent=1) + "\n"
        write_atomically(OUT / f"{name}.json", text)
        print(f"{name}: {len(data['claims'])} claims, {data['seconds']} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
