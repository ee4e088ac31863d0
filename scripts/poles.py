"""Pole loci of the AS800 model: the seed paper's Figs. 2-5 and the station-keeping trims.

Sweeps the wind for the paper's four cases (hover and 2 m/s airspeed, longitudinal and
lateral wind, 0-5 m/s) with both formulations and full aerodynamics, and the station-keeping
trims from calm air to the envelope; writes the pole maps (PNG), the data (JSON) and a
markdown report that checks each claim the paper makes about its figures.

Usage::

    python scripts/poles.py                 # results/poles/
    python scripts/poles.py --docs          # also docs/figures/ and docs/analysis.md
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

from tqdm import tqdm

from airship_gym.analysis.plotting import atomic_write_text
from airship_gym.analysis.study import ENVELOPE_DIRECTIONS, claims_reasons, run_pole_study
from airship_gym.util.validation import check_array, check_int, check_output_dir

ROOT = Path(__file__).resolve().parent.parent
BEGIN = "<!-- BEGIN GENERATED: scripts/poles.py -->"
END = "<!-- END GENERATED: scripts/poles.py -->"


def _update_docs_page(page: Path, body: str) -> None:
    """Replace the generated block of ``page`` (between BEGIN and END) with ``body``."""
    text = page.read_text(encoding="utf-8")
    pat = re.compile(re.escape(BEGIN) + r".*?" + re.escape(END), re.S)
    if not pat.search(text):
        raise SystemExit(f"{page.name}: no generated block ({BEGIN} ... {END}) to replace")
    block = f"{BEGIN}\n\n{body.strip()}\n\n{END}"
    atomic_write_text(page, pat.sub(lambda _: block, text))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path("results/poles"),
                    help="output folder for PNG, JSON and the report (default results/poles)")
    ap.add_argument("--docs", action="store_true",
                    help="also write docs/figures/*.png, docs/poles-report.md and the "
                         "generated block of docs/analysis.md")
    ap.add_argument("--n-paper", type=int, default=21,
                    help="wind speeds in the paper's 0-5 m/s range (default 21)")
    ap.add_argument("--n-station", type=int, default=31,
                    help="wind speeds from 0 to the station-keeping envelope (default 31)")
    ap.add_argument("--envelope-directions", type=float, nargs="+",
                    default=list(ENVELOPE_DIRECTIONS), metavar="DEG",
                    help="wind directions off the nose for the envelope table (default "
                         f"{' '.join(f'{d:g}' for d in ENVELOPE_DIRECTIONS)})")
    ap.add_argument("--dpi", type=int, default=100,
                    help="figure resolution, 1-1200 (default 100)")
    args = ap.parse_args(argv)
    if args.n_paper < 2 or args.n_station < 2:
        ap.error("--n-paper and --n-station must be at least 2")
    try:
        check_int(args.dpi, "--dpi", low=1, high=1200)
        check_array(args.envelope_directions, "--envelope-directions", [(None,)])
        check_output_dir(args.out)
        if args.docs:
            check_output_dir(ROOT / "docs" / "figures", "--docs (docs/figures)")
            check_output_dir(ROOT / "docs", "--docs (docs)")
    except (TypeError, ValueError) as exc:
        ap.error(str(exc))

    study = run_pole_study(n_paper=args.n_paper, n_station=args.n_station, progress=tqdm,
                           envelope_directions=args.envelope_directions)
    written = study.write(args.out, dpi=args.dpi, progress=tqdm)
    for key, path in written.items():
        print(f"{key}: {path}")
    if args.docs:
        docs = ROOT / "docs"
        # The JSON stays with the results; the docs keep the figures and the report.
        w = study.write(docs, figures_dir=docs / "figures", figure_link="figures",
                        dpi=args.dpi, progress=tqdm, write_json=False)
        stems = [k for k in w if k != "report"]
        body = (study.report_body("figures", stems) + "\n### Reasons\n\n"
                + claims_reasons(study.claims))
        _update_docs_page(docs / "analysis.md", body)
        print(f"docs: {docs / 'analysis.md'}, {w['report']}, {docs / 'figures'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
