"""The reference table of the benchmark, built from the committed results files.

Usage::

    python scripts/reference_table.py            # print it
    python scripts/reference_table.py --write    # write it into README.md and docs/benchmark.md

Every row comes from a results file under ``docs/results/benchmark/`` (written by
``scripts/benchmark_suite.py`` for the MPC and by ``scripts/evaluate.py --out
docs/results/benchmark`` for the others); a file that is not there gives "not run". The table
sits between the markers ``<!-- reference-table:start -->`` and ``<!-- reference-table:end -->``
of each page; ``tests/test_reference_table.py`` checks that the pages hold what the files say.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results" / "benchmark"
START, END = "<!-- reference-table:start -->", "<!-- reference-table:end -->"
PAGES = (ROOT / "README.md", ROOT / "docs" / "benchmark.md")

#: (label, results file, policy name inside it, how it was made)
ROWS = (
    ("oracle MPC (true state, airship, wind)", "mpc-oracle_{suite}_as_built.json", "mpc-oracle",
     "python scripts/benchmark_suite.py mpc-oracle {suite} --as-built"),
    ("shipped PPO (`pretrained`, robust)", "{suite}_as_built.json", "ppo-robust",
     "python scripts/evaluate.py --policy pretrained --policy nominal --policy lqi --policy lqr "
     "--suite {suite} --as-built --out docs/results/benchmark"),
    ("shipped PPO (`nominal`)", "{suite}_as_built.json", "ppo-nominal", None),
    ("LQI", "{suite}_as_built.json", "lqi", None),
    ("LQR", "{suite}_as_built.json", "lqr", None),
)
#: Rows on the bare model (no lags, no noise): the MPC's own prediction model.
BARE_ROWS = (
    ("oracle MPC, bare model", "mpc-oracle_small_bare.json", "mpc-oracle",
     "python scripts/benchmark_suite.py mpc-oracle small"),
    ("oracle MPC, bare model, reversible engines and +/-120 deg vectoring",
     "mpc-oracle_small_bare_reversible.json", "mpc-oracle",
     "python scripts/benchmark_suite.py mpc-oracle small --actuator-limits reversible"),
)


def _report(name: str, policy: str):
    path = RESULTS / name
    if not path.exists():
        return None
    data = json.loads(path.read_text())
    for r in data if isinstance(data, list) else [data]:
        if r.get("policy") == policy:
            return r
    return None


def _score(r, key="twr5_after30", feasible=False) -> str:
    if r is None:
        return "not run"
    s = r.get("feasible", {}).get("summary") if feasible else r["summary"]
    if not s or s.get(key) is None:
        return "-"
    return f"{s[key]:.3f}"


def _bins(r) -> str:
    if r is None:
        return "not run"
    return " / ".join(f"{b['twr5_after30']:.2f}" for b in r["by_wind_bin"])


def _activity(r) -> str:
    if r is None:
        return "-"
    s = r["summary"]
    travel = s.get("vectoring_travel")
    travel = "-" if travel is None or travel != travel else f"{travel:.0f}"
    return f"{s['action_rate']:.3f} / {travel} / {s['saturated']:.2f}"


def table() -> str:
    """The reference table (markdown) from the results files."""
    lines = ["| controller | `small` | `small` per wind bin, 0-1 / 1-2 / 2-3 / 3-4 / 4-5 m/s | "
             "`turbulence` | `mismatch` (cases with a trim) | activity on `small`: command "
             "change per step / vectoring travel (deg/s) / time on a bound | results |",
             "|---|---:|---|---:|---:|---|---|"]
    for label, pattern, policy, _ in ROWS + BARE_ROWS:
        small = _report(pattern.format(suite="small"), policy)
        bare = pattern in [b[1] for b in BARE_ROWS]
        turb = None if bare else _report(pattern.format(suite="turbulence"), policy)
        mism = None if bare else _report(pattern.format(suite="mismatch"), policy)
        files = ", ".join(f"`{pattern.format(suite=s)}`" for s in (
            ("small",) if bare else ("small", "turbulence", "mismatch")))
        lines.append(f"| {label} | {_score(small)} | {_bins(small)} | "
                     f"{'' if bare else _score(turb)} | "
                     f"{'' if bare else _score(mism, feasible=True)} | {_activity(small)} | "
                     f"{files} |")
    cmds = sorted({c.format(suite="SUITE") for *_, c in ROWS + BARE_ROWS if c})
    lines += ["", "TWR5 after 30 s (the fraction of time within 5 m of the station from 30 s on; "
              "actuators and sensors as built unless the row says bare; the same seeds for "
              "every controller). Files in `docs/results/benchmark/`; each made by one of:", ""]
    lines += [f"- `{c}` (SUITE: small, turbulence, mismatch)" for c in cmds]
    lines += ["", "Not in the table yet: the deployable MPC (`python scripts/benchmark_suite.py "
              "mpc small --as-built`), whose suite as built outlasted the time it was given "
              "(more than 55 minutes on one core: it sets its QP up anew every second), and the "
              "MPC on `turbulence` and `mismatch`."]
    return "\n".join(lines)


def write(pages=PAGES) -> None:
    """Put :func:`table` between the markers of each page."""
    t = table()
    for page in pages:
        text = page.read_text()
        a, b = text.index(START) + len(START), text.index(END)
        page.write_text(text[:a] + "\n" + t + "\n" + text[b:])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help="write it into README and the docs")
    args = ap.parse_args(argv)
    if args.write:
        write()
    print(table())
    return 0


if __name__ == "__main__":
    sys.exit(main())
