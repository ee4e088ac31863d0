"""The pole study behind ``scripts/poles.py``: the paper's Figs. 2-5 and station keeping.

:func:`run_pole_study` sweeps the cases of :mod:`~airship_gym.analysis.loci` for both
formulations with full aerodynamics (the paper's "complete nonlinear model"), evaluates the
paper's claims (:mod:`~airship_gym.analysis.report`), and computes the station-keeping
envelope and open-loop poles. :meth:`PoleStudy.write` saves figures (PNG), data (JSON) and a
markdown report.
"""

from __future__ import annotations

import json
import math
import subprocess
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..dynamics.model import AirshipModel
from ..parameters.airship import AirshipParams
from .hover_analytic import (
    hover_pendulum_frequencies,
    pitch_polynomial_eq55,
    roll_polynomial_eq56,
)
from .linearize import lateral, linearize, longitudinal
from .loci import CASES, PAPER_WIND_RANGE, sweep
from .modes import mode_table, modes, poles
from .plotting import atomic_write_text, plot_loci
from .report import evaluate_claims
from .trim import envelope_trim, max_holdable_wind, trim_station_keeping

__all__ = ["PoleStudy", "run_pole_study", "claims_table_compact", "claims_reasons",
           "PAPER_CASES", "STATION_SPEEDS"]

PAPER_CASES = ("fig2", "fig3", "fig4", "fig4_headwind", "fig5")
FORMULATIONS = ("kirchhoff", "paper")
#: Headwinds (m/s) at which the report tabulates the station-keeping modes.
STATION_SPEEDS = (0.0, 3.0, 5.0)
#: Off-nose wind directions (deg) at which the report gives the fixed-heading envelope.
ENVELOPE_DIRECTIONS = (0.0, 0.5, 1.0, 2.0, 5.0, 90.0)


@dataclass
class PoleStudy:
    """Everything the pole report shows (see :func:`run_pole_study`)."""

    params: AirshipParams
    paper: dict  # {formulation: {case: Locus}}
    station: dict  # {case: {formulation: Locus}}
    claims: list
    envelope: dict  # {direction deg: (speed, TrimResult)}
    station_tables: list  # [(speed, TrimResult, modes)]
    hover_check: dict
    notes: dict = field(default_factory=dict)

    # ------------------------------------------------------------------ outputs
    def to_json(self) -> dict:
        """All loci, trims, the envelope and the claim verdicts as plain data."""
        return {
            "params": self.params.name,
            "paper_cases": {f: {k: L.as_dict() for k, L in by.items()}
                            for f, by in self.paper.items()},
            "station_keeping": {k: {f: L.as_dict() for f, L in by.items()}
                                for k, by in self.station.items()},
            "envelope": {str(d): {"speed": s, "trim": t.as_dict()}
                         for d, (s, t) in self.envelope.items()},
            "claims": self.claims,
            "hover_check": self.hover_check,
            "notes": self.notes,
        }

    def figures(self) -> dict[str, tuple[dict, str]]:
        """``{file stem: (loci by row label, title)}`` of the figures."""
        out = {}
        for key in ("fig2", "fig3", "fig4", "fig5"):
            c = CASES[key]
            out[f"poles_{key}"] = ({f: self.paper[f][key] for f in FORMULATIONS},
                                   f"Paper Fig. {c.paper_figure}: {c.title} "
                                   "(full aerodynamics)")
        sk = self.station["station_headwind"]
        out["poles_station_headwind"] = (
            {"kirchhoff = paper": sk["kirchhoff"]},
            "Station keeping, headwind from 0 to the envelope (full aerodynamics)")
        return out

    def write(self, out_dir: str | Path, figures_dir: str | Path | None = None,
              figure_link: str | None = None, dpi: int = 100,
              progress: Callable | None = None, write_json: bool = True) -> dict[str, Path]:
        """Write the PNGs, ``poles.json`` and ``poles-report.md``.

        Parameters
        ----------
        out_dir : path
            Folder for the JSON and the report (and the figures unless ``figures_dir``).
        figures_dir : path, optional
            Folder for the PNGs.
        figure_link : str, optional
            How the report links the figures (default: relative to ``out_dir``).
        dpi : int
            Figure resolution.
        progress : callable, optional
            Wraps the iterable of figures (e.g. ``tqdm.tqdm``).
        write_json : bool
            Also write ``poles.json``.

        Returns
        -------
        dict
            ``{"json": path, "report": path, <figure stem>: path, ...}``.
        """
        out_dir = Path(out_dir)
        fig_dir = Path(figures_dir) if figures_dir is not None else out_dir
        if figure_link is None:
            try:
                figure_link = fig_dir.resolve().relative_to(out_dir.resolve()).as_posix()
            except ValueError:
                figure_link = fig_dir.as_posix()
        written: dict[str, Path] = {}
        figs = self.figures()
        items = list(figs.items())
        for stem, (loci, title) in (progress(items) if progress else items):
            written[stem] = plot_loci(loci, fig_dir / f"{stem}.png", title, dpi=dpi)
        if write_json:
            jp = out_dir / "poles.json"
            atomic_write_text(jp, json.dumps(self.to_json(), indent=1, default=_json_default)
                              + "\n")
            written["json"] = jp
        rp = out_dir / "poles-report.md"
        atomic_write_text(rp, self.report_markdown(figure_link, list(figs)))
        written["report"] = rp
        return written

    # ------------------------------------------------------------------ report
    def report_body(self, figure_link: str = "figures", figure_stems=None) -> str:
        """The report without its title: tables and figures (markdown)."""
        p = self.params
        hc = self.hover_check
        env0, _ = self.envelope[0.0]
        env90, _ = self.envelope[90.0]
        lines = []
        lines += [
            "### Hover poles: model against the closed forms",
            "",
            "Formulation \"paper\", aerodynamics off, hover (airspeed 0) with the wind "
            f"({hc['wind_body'][0]:g}, {hc['wind_body'][1]:g}, {hc['wind_body'][2]:g}) m/s "
            "in body axes:",
            "",
            "| quantity | closed form | linearized model |",
            "|---|---|---|",
            f"| pitch pendulum wn (Eq. 55), rad/s | {hc['w_theta_closed']:.4f} | "
            f"{hc['w_theta_model']:.4f} |",
            f"| roll pendulum wn (Eq. 56), rad/s | {hc['w_phi_closed']:.4f} | "
            f"{hc['w_phi_model']:.4f} |",
            f"| max abs(A_v - Eq. 49) | - | {hc['lon_err']:.1e} |",
            f"| max abs(A_h - Eq. 50) | - | {hc['lat_err']:.1e} |",
            f"| pitch pole real part, n_qq m a_z w_w / 2 (Eq. 55), 1/s | "
            f"{hc['pitch_re_closed']:+.4f} | {hc['pitch_re_model']:+.4f} |",
            "",
            "### The paper's claims about its Figs. 2-5 (Sec. IV)",
            "",
            "Both formulations with the full aerodynamics, winds 0-5 m/s, heading north; "
            "\"longitudinal wind\" is u_w > 0 (the headwind variant of Fig. 4 is in the "
            "JSON, case `fig4_headwind`). Criteria: a frequency changes if it moves by more "
            "than 1 %; poles are insensitive if none moves by more than 1 % of its distance "
            "from the origin.",
            "",
            claims_table_compact(self.claims),
            "",
            "### Station keeping: the envelope",
            "",
            f"Largest holdable wind, heading fixed, by direction off the nose "
            f"(neutral buoyancy, thrust 0-{p.thrust_max:g} N per engine):",
            "",
            "| wind from (deg off the nose) | largest wind (m/s) | actuators on a bound | "
            "roll, pitch (deg) |",
            "|---|---|---|---|",
        ]
        for d, (s, t) in self.envelope.items():
            att = t.attitude_deg
            sat = ", ".join(t.saturated) if s > 0 else "(no trim above 0)"
            lines.append(f"| {d:g} | {s:.3f} | {sat} | {att[0]:.1f}, {att[1]:.1f} |")
        side = ("A wind from the side at fixed heading cannot be held at any speed: the "
                "engines thrust only in the x-z plane, with no axial airspeed their thrust must "
                "vanish, and then the tail motor cannot balance both the side force and its "
                "own yaw moment." if env90 == 0.0 else
                f"A wind from the side at fixed heading can be held up to {env90:.3f} m/s.")
        none = [d for d, (s_, _) in self.envelope.items() if s_ == 0.0 and d > 0]
        off = (f" From {min(none):g} deg off the nose on, the search (continuation in wind "
               "speed, and in direction from the headwind trims) finds no trim at any wind "
               "speed: the rudder, the differential thrust and the tail motor fall short of "
               "the hull's Munk yaw moment, whose slope exceeds the fins' weathercock "
               "stiffness. A station-keeping airship must turn into the wind." if none else "")
        lines += [
            "",
            f"Headwind: the limit, {env0:.3f} m/s, is where both engines reach "
            f"{p.thrust_max:g} N (the axial-drag estimate "
            f"sqrt(2 T_max / (1/2 rho Vol^(2/3) C_D0)) = {self.notes['drag_limit']:.3f} m/s). "
            + side + off + " Off the nose the trims use large roll angles (the solver allows "
            "45 deg), and the holdable winds need not form an interval: light winds a few "
            "degrees off the nose cannot be held where moderate ones can.",
            "",
            "### Station keeping: open-loop poles",
            "",
            f"Nose into the wind; both formulations give the same A (largest difference "
            f"{self.notes['formulation_diff']:.1e} over the headwind sweep), and a wind from "
            f"starboard with the heading free gives the same poles as the headwind (largest "
            f"difference {self.notes['crosswind_free_diff']:.1e} 1/s).",
            "",
        ]
        for s, t, md in self.station_tables:
            sat = ", ".join(t.saturated) or "none"
            lines += [mode_table(md, title=f"Headwind {s:g} m/s (actuators on a bound: "
                                          f"{sat})"), ""]
        if figure_stems:
            lines += ["### Figures", ""]
            for stem in figure_stems:
                _, title = self.figures()[stem]
                lines += [f"![{title}]({figure_link}/{stem}.png)", ""]
        return "\n".join(lines)

    def report_markdown(self, figure_link: str = "figures", figure_stems=None) -> str:
        """The full report (title, provenance and :meth:`report_body`)."""
        rev = self.notes.get("revision", "unknown")
        return "\n".join([
            "# Pole loci of the AS800 model and the seed paper's Figs. 2-5",
            "",
            f"Generated by `scripts/poles.py` (revision {rev}) with parameters "
            f"`{self.params.name}`. Do not edit; rerun the script.",
            "",
            self.report_body(figure_link, figure_stems),
            "### Reasons",
            "",
            claims_reasons(self.claims),
        ])


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, complex):
        return [o.real, o.imag]
    raise TypeError(f"not JSON serializable: {type(o).__name__}")


def _reason_ids(rows) -> dict[str, str]:
    ids: dict[str, str] = {}
    for r in rows:
        for res in r["results"].values():
            ids.setdefault(res["why"], f"R{len(ids) + 1}")
    return ids


def claims_table_compact(rows, formulations=FORMULATIONS) -> str:
    """Claims table with the reasons as references ``R1, R2, ...`` (see
    :func:`claims_reasons`)."""
    ids = _reason_ids(rows)
    head = ("| Fig. | the paper says | " + " | ".join(f"{f} + full aero" for f in formulations)
            + " |")
    lines = [head, "|" + "---|" * (2 + len(formulations))]
    for r in rows:
        cells = []
        for f in formulations:
            res = r["results"][f]
            cells.append(f"**{res['status']}** ({ids[res['why']]}): {res['measured']}")
        lines.append(f"| {r['key']} | \"{r['quote']}\" | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def claims_reasons(rows) -> str:
    """The numbered reasons the compact claims table refers to."""
    return "\n".join(f"- **{i}**: {why}" for why, i in _reason_ids(rows).items()) + "\n"


def _revision() -> str:
    """Short git revision of the code that made the report, marked if that code has local
    changes."""
    here = Path(__file__).resolve().parent
    try:
        rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, check=True, cwd=here).stdout.strip()
        top = Path(subprocess.run(["git", "rev-parse", "--show-toplevel"], capture_output=True,
                                  text=True, check=True, cwd=here).stdout.strip())
        paths = ["airship_gym/analysis", "airship_gym/dynamics", "airship_gym/parameters",
                 "airship_gym/data", "scripts/poles.py"]
        dirty = subprocess.run(["git", "status", "--porcelain", "--", *paths],
                               capture_output=True, text=True, check=True,
                               cwd=top).stdout.strip()
        return rev + (" with local changes" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def _hover_check(params: AirshipParams, wind_body=(-3.0, 0.0, 1.0)) -> dict:
    """Numerical hover subsystems (paper, no aero) against Eqs. 49, 50, 55, 56."""
    from .hover_analytic import hover_lateral_exact, hover_longitudinal_exact

    m = AirshipModel(params, "paper", aerodynamics=False)
    x = np.zeros(12)
    x[6:9] = wind_body
    A, _ = linearize(m, x, np.zeros(7), wind_body)
    Av, Ah = longitudinal(A), lateral(A)
    wt, wp = hover_pendulum_frequencies(params)
    pv = np.roots(pitch_polynomial_eq55(params, wind_body))
    lam_v = [l for l in poles(Av) if l.imag > 0]
    lam_h = [l for l in poles(Ah) if l.imag > 0]
    return {
        "wind_body": list(wind_body),
        "w_theta_closed": wt, "w_phi_closed": wp,
        # |lambda| of the damped pair is the undamped frequency (s^2 + c s + wn^2).
        "w_theta_model": float(abs(lam_v[0])), "w_phi_model": float(abs(lam_h[0])),
        "lon_err": float(np.abs(Av - hover_longitudinal_exact(params, wind_body)).max()),
        "lat_err": float(np.abs(Ah - hover_lateral_exact(params, wind_body)).max()),
        "pitch_re_closed": float(pv.real.max()), "pitch_re_model": float(lam_v[0].real),
        "roll_poly_eq56": roll_polynomial_eq56(params, wind_body).tolist(),
    }


def run_pole_study(params: AirshipParams | None = None, n_paper: int = 21,
                   n_station: int = 31, progress: Callable | None = None,
                   envelope_directions=ENVELOPE_DIRECTIONS) -> PoleStudy:
    """Sweep every case, evaluate the claims, compute the envelope and station-keeping poles.

    Parameters
    ----------
    params : AirshipParams, optional
        The AS800 default if omitted.
    n_paper : int
        Wind speeds in the paper's 0-5 m/s range.
    n_station : int
        Wind speeds from 0 to the station-keeping envelope.
    progress : callable, optional
        Wraps iterables of work items (e.g. ``tqdm.tqdm``).
    envelope_directions : sequence of float
        Wind directions off the nose (deg) of the envelope table; 0 and 90 are always
        included.

    Returns
    -------
    PoleStudy
    """
    params = params if params is not None else AirshipParams.as800()
    wrap = progress if progress is not None else (lambda it, **kw: it)
    models = {f: AirshipModel(params, f, aerodynamics=True) for f in FORMULATIONS}
    paper_speeds = np.linspace(*PAPER_WIND_RANGE, n_paper)
    paper: dict = {f: {} for f in FORMULATIONS}
    jobs = [(f, k) for f in FORMULATIONS for k in PAPER_CASES]
    for f, k in wrap(jobs, desc="paper cases"):
        paper[f][k] = sweep(models[f], k, paper_speeds)
    claims = evaluate_claims(paper, params)

    km = models["kirchhoff"]
    env = {}
    dirs = sorted({0.0, 90.0, *(float(d) for d in envelope_directions)})
    for d in wrap(dirs, desc="envelope"):
        env[float(d)] = (max_holdable_wind(km, d), envelope_trim(km, d))
    top = env[0.0][0] * (1.0 - 1e-6)
    st_speeds = np.linspace(0.0, top, n_station)
    station: dict = {"station_headwind": {}, "station_crosswind": {},
                     "station_crosswind_free": {}}
    for f in wrap(FORMULATIONS, desc="station keeping"):
        station["station_headwind"][f] = sweep(models[f], "station_headwind", st_speeds)
        station["station_crosswind"][f] = sweep(models[f], "station_crosswind")
    station["station_crosswind_free"]["kirchhoff"] = sweep(km, "station_crosswind_free",
                                                           st_speeds)
    hk, hp = station["station_headwind"]["kirchhoff"], station["station_headwind"]["paper"]
    fdiff = max(float(np.abs(a.A - b.A).max()) for a, b in zip(hk.points, hp.points,
                                                                 strict=True))
    cfree = station["station_crosswind_free"]["kirchhoff"]
    cdiff = max(float(np.abs(np.sort_complex(a.poles) - np.sort_complex(b.poles)).max())
                for a, b in zip(hk.points, cfree.points, strict=True))

    tables = []
    for s in STATION_SPEEDS:
        if s > env[0.0][0]:
            continue
        t = trim_station_keeping(km, (-s, 0.0, 0.0))
        A, _ = linearize(km, t.state, t.action, t.wind_ned)
        tables.append((s, t, modes(A, params=params, state=t.state)))
    t_env = env[0.0][1]
    A, _ = linearize(km, t_env.state, t_env.action, t_env.wind_ned)
    tables.append((round(env[0.0][0], 3), t_env, modes(A, params=params, state=t_env.state)))

    drag_limit = math.sqrt(2 * params.thrust_max
                           / (0.5 * params.rho * params.volume ** (2 / 3) * params.C_D0))
    notes = {"revision": _revision(), "formulation_diff": fdiff, "crosswind_free_diff": cdiff,
             "drag_limit": drag_limit}
    return PoleStudy(params, paper, station, claims, env, tables, _hover_check(params), notes)

