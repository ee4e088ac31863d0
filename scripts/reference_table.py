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
     "python scripts/benchmark_suite.py mpc-oracle {suite} --as-built --workers 2"),
    ("deployable MPC (what a policy sees)", "mpc_{suite}_as_built.json", "mpc",
     "python scripts/benchmark_suite.py mpc {suite} --as-built --workers 2"),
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
     "python scripts/benchmark_suite.py mpc-oracle small --workers 2"),
    ("oracle MPC, bare model, reversible engines and +/-120 deg vectoring",
     "mpc-oracle_small_bare_reversible.json", "mpc-oracle",
     "python scripts/benchmark_suite.py mpc-oracle small --actuator-limits reversible "
     "--workers 2"),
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


#: Why a results file is missing, by suite (printed under the table).
NOT_RUN = {"mismatch": "640 episodes: 33-37 minutes per MPC variant on two worker processes"}
#: The shipped policy's targets against the bound (the benchmark-bound issue's point 4).
TARGET_FRACTION, TARGET_TRAVEL = 0.97, 2.0
#: Said where the oracle scores below the policy by more than 1 %: there it bounds nothing.
BELOW = " (the oracle below PPO: no bound here)"


def _files(pattern: str, bare: bool) -> str:
    if bare:
        return f"`{pattern}`"
    return f"`{pattern.format(suite='*')}`"


def table(compact: bool = False) -> str:
    """The reference table (markdown) from the results files; ``compact`` (the README's)
    leaves out the actuator activity."""
    head = ("| controller | `small` | `small` per wind bin, 0-1 / 1-2 / 2-3 / 3-4 / 4-5 m/s | "
            "`turbulence` | `mismatch` (cases with a trim) |")
    rule = "|---|---:|---|---:|---:|"
    if not compact:
        head += (" activity on `small`: command change per step / vectoring travel (deg/s) / "
                 "time on a bound |")
        rule += "---|"
    lines = [head + " results |", rule + "---|"]
    missing = []
    for label, pattern, policy, _ in ROWS + BARE_ROWS:
        small = _report(pattern.format(suite="small"), policy)
        bare = pattern in [b[1] for b in BARE_ROWS]
        turb = None if bare else _report(pattern.format(suite="turbulence"), policy)
        mism = None if bare else _report(pattern.format(suite="mismatch"), policy)
        if not bare:
            missing += [(label, s) for s, r in (("turbulence", turb), ("mismatch", mism))
                        if r is None]
        row = (f"| {label} | {_score(small)} | {_bins(small)} | "
               f"{'' if bare else _score(turb)} | "
               f"{'' if bare else _score(mism, feasible=True)} |")
        if not compact:
            row += f" {_activity(small)} |"
        lines.append(row + f" {_files(pattern, bare)} |")
    lines += ["", "TWR5 after 30 s (the fraction of time within 5 m of the station from 30 s on; "
              "actuators and sensors as built unless the row says bare; the same seeds for "
              "every controller). Files in `docs/results/benchmark/` (`*`: the suite); each "
              "made by one of:", ""]
    for *_, c in ROWS + BARE_ROWS:
        if c:
            lines.append(f"- `{c.format(suite='SUITE')}`" if "{suite}" in c else f"- `{c}`")
    if missing:
        by_suite: dict = {}
        for label, suite in missing:
            by_suite.setdefault(suite, []).append(label.split(" (")[0])
        parts = [f"{', '.join(v)} on `{k}`" + (f" ({NOT_RUN[k]})" if k in NOT_RUN else "")
                 for k, v in by_suite.items()]
        lines += ["", "Not run: " + "; ".join(parts) + "."]
    return "\n".join(lines)


def _feasible_by_airship(r) -> dict:
    out: dict = {}
    for e in r["episodes"]:
        if e.get("feasibility", "feasible") == "feasible":
            out.setdefault(e["airship"], []).append(e["twr5_after30"])
    return {k: sum(v) / len(v) for k, v in out.items()}


def _verdict(ok: bool) -> str:
    return "yes" if ok else "**no**"


def _fraction_row(what: str, ppo: float, oracle: float) -> str:
    """A target row: PPO's score at least ``TARGET_FRACTION`` of the oracle's."""
    f = ppo / max(oracle, 1e-9)
    return (f"| {what}: PPO >= {TARGET_FRACTION} x oracle | {ppo:.3f} / {oracle:.3f} = "
            f"{f:.3f}{BELOW if f > 1.01 else ''} | {_verdict(f >= TARGET_FRACTION)} |")


def targets() -> str:
    """The shipped policy against its targets (markdown): at least ``TARGET_FRACTION`` of the
    oracle MPC's score in every wind bin of `small` and on every `mismatch` airship (cases with
    a trim), at or above the deployable MPC on every suite, vectoring travel at most
    ``TARGET_TRAVEL`` times the deployable MPC's."""
    ppo, oracle, deploy = "ppo-robust", "mpc-oracle", "mpc"
    rows = ["| target | measured | met |", "|---|---|---|"]

    p = _report("small_as_built.json", ppo)
    o = _report("mpc-oracle_small_as_built.json", oracle)
    if p and o:
        for k, (bp, bo) in enumerate(zip(p["by_wind_bin"], o["by_wind_bin"], strict=True)):
            rows.append(_fraction_row(f"`small` {k}-{k + 1} m/s", bp["twr5_after30"],
                                      bo["twr5_after30"]))
    pm = _report("mismatch_as_built.json", ppo)
    om = _report("mpc-oracle_mismatch_as_built.json", oracle)
    if pm and om:
        a, b = _feasible_by_airship(pm), _feasible_by_airship(om)
        for name in sorted(a):
            rows.append(_fraction_row(f"`mismatch` {name}", a[name], b.get(name, 0.0)))
    else:
        rows.append(f"| `mismatch` per airship: PPO >= {TARGET_FRACTION} x oracle | not run | "
                    "not run |")
    for suite in ("small", "turbulence", "mismatch"):
        p = _report(f"{suite}_as_built.json", ppo)
        d = _report(f"mpc_{suite}_as_built.json", deploy)
        if not (p and d):
            rows.append(f"| `{suite}`: PPO >= deployable MPC | not run | not run |")
            rows.append(f"| `{suite}`: PPO's vectoring travel <= {TARGET_TRAVEL} x deployable "
                        "MPC's | not run | not run |")
            continue
        key = "feasible" if suite == "mismatch" else None
        sp = (p[key] if key else p)["summary"]["twr5_after30"]
        sd = (d[key] if key else d)["summary"]["twr5_after30"]
        rows.append(f"| `{suite}`: PPO >= deployable MPC | {sp:.3f} / {sd:.3f} | "
                    f"{_verdict(sp >= sd)} |")
        tp, td = p["summary"]["vectoring_travel"], d["summary"]["vectoring_travel"]
        rows.append(f"| `{suite}`: PPO's vectoring travel <= {TARGET_TRAVEL} x deployable MPC's | "
                    f"{tp:.0f} / {td:.0f} deg/s = {tp / td:.2f} | "
                    f"{_verdict(tp <= TARGET_TRAVEL * td)} |")
    return "\n".join(rows)


def page_block(page: Path) -> str:
    """What goes between the markers of ``page``: the compact table in the README, the full
    table and the targets on the benchmark page."""
    if page.name == "README.md":
        return table(compact=True)
    return table() + "\n\nThe shipped policy (`pretrained`) against its targets:\n\n" + targets()


def write(pages=PAGES) -> None:
    """Put :func:`page_block` between the markers of each page."""
    for page in pages:
        text = page.read_text()
        a, b = text.index(START) + len(START), text.index(END)
        page.write_text(text[:a] + "\n" + page_block(page) + "\n" + text[b:])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help="write it into README and the docs")
    args = ap.parse_args(argv)
    if args.write:
        write()
    print(table() + "\n\n" + targets())
    return 0


if __name__ == "__main__":
    sys.exit(main())
