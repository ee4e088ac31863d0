"""The seed paper's claims about its Figs. 2-5, checked against swept pole loci.

Sec. IV of the paper describes its pole plots in words. :data:`CLAIMS` lists each statement
with a quantitative reading of it; :func:`evaluate_claims` applies them to the loci of
:func:`~airship_gym.analysis.loci.sweep` for each formulation, and :func:`claims_table`
renders the verdicts with the measured numbers and the reason (model, formulation,
aerodynamics). The criteria, all over the paper's 0-5 m/s range:

- a frequency *changes* if ``|wn(5) / wn(0) - 1| > 1 %`` (:data:`FREQ_TOL`);
- a group of poles is *insensitive* if no non-neutral pole moves by more than 1 % of its
  zero-wind distance from the origin (or 0.002 1/s near the origin);
- a *tendency toward instability* is a real part that grows by more than 1 % of ``wn(0)``;
- *more damped than at hover*: both pendulums have a larger damping ratio at 2 m/s than at
  hover at every wind speed, and no pole lies further right than the hover's rightmost pole.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from .loci import Locus, Track

__all__ = ["Claim", "CLAIMS", "Verdict", "evaluate_claims", "claims_table", "FREQ_TOL"]

#: Relative change of a natural frequency over the sweep that counts as a change.
FREQ_TOL = 0.01
#: Pole movement that counts as a change, relative to the zero-wind |lambda| ...
MOVE_TOL = 0.01
#: ... or absolute, 1/s, for poles near the origin.
MOVE_ABS = 0.002

REPRODUCED = "reproduced"
NOT_REPRODUCED = "not reproduced"
PARTLY = "partly"


@dataclass(frozen=True)
class Verdict:
    """Outcome of one claim for one formulation: status and the measured numbers."""

    status: str
    measured: str


@dataclass(frozen=True)
class Claim:
    """A statement of the paper about one of its figures, and how to test it.

    Attributes
    ----------
    key : str
        Identifier, e.g. ``"2b"``.
    figure : int
        The paper's figure.
    quote : str
        The paper's words (Sec. IV).
    case : str
        The :data:`~airship_gym.analysis.loci.CASES` key it is tested on.
    test : callable
        ``test(loci)`` with ``loci`` a mapping ``case key -> Locus`` of one formulation;
        returns a :class:`Verdict`.
    why : dict
        ``{formulation: {status: text}}``: the reason for each outcome.
    """

    key: str
    figure: int
    quote: str
    case: str
    test: Callable[[Mapping[str, Locus]], Verdict]
    why: Mapping[str, Mapping[str, str]]


# ----------------------------------------------------------------------------- measures
def _oscillation(locus: Locus, dof: str) -> Track:
    """The upper track of the ``dof`` pendulum (``pitch`` or ``roll``)."""
    return locus.track(f"{dof} pendulum")


def _f(x: float, fmt: str = ".3f") -> str:
    """Format without a negative zero."""
    return format(round(float(x), 6) + 0.0, fmt)


def _rel(v: np.ndarray) -> float:
    return float(v[-1] / v[0] - 1.0) if v[0] != 0 else math.nan


def _moves(locus: Locus, group: str) -> tuple[float, str]:
    """Largest relative movement of the group's non-neutral poles, and which mode."""
    worst, who = 0.0, "-"
    for t in locus.tracks:
        if t.neutral or t.group != group or not t.upper:
            continue
        ev = t.eigenvalues
        move = float(np.max(np.abs(ev - ev[0])))
        rel = move / max(abs(ev[0]), MOVE_ABS / MOVE_TOL)
        if rel > worst:
            worst, who = rel, t.label
    return worst, who


def _fmt_track(t: Track, speeds: np.ndarray) -> str:
    return (f"{t.label}: wn {_f(t.wn[0])} -> {_f(t.wn[-1])} rad/s "
            f"({_f(_rel(t.wn), '+.1%')}), zeta {_f(t.zeta[0])} -> {_f(t.zeta[-1])} "
            f"over {speeds[0]:.0f}-{speeds[-1]:.0f} m/s")


def _insensitive(case: str, group: str) -> Callable[[Mapping[str, Locus]], Verdict]:
    def test(loci):
        L = loci[case]
        worst, who = _moves(L, group)
        status = REPRODUCED if worst <= MOVE_TOL else NOT_REPRODUCED
        return Verdict(status, f"largest {group} pole movement {worst:.2%} of abs(lambda) "
                               f"({who})")
    return test


def _frequency(case: str, dof: str, sign: int) -> Callable[[Mapping[str, Locus]], Verdict]:
    def test(loci):
        L = loci[case]
        t = _oscillation(L, dof)
        ch = _rel(t.wn)
        ok = ch * sign > FREQ_TOL
        return Verdict(REPRODUCED if ok else NOT_REPRODUCED, _fmt_track(t, L.speeds))
    return test


def _frequency_with_variant(case: str, variant: str, dof: str, sign: int):
    """Like :func:`_frequency`, also quoting the result of the ``variant`` case."""
    base = _frequency(case, dof, sign)

    def test(loci):
        v = base(loci)
        if variant in loci:
            t = _oscillation(loci[variant], dof)
            return Verdict(v.status, f"{v.measured}; with a headwind instead: wn "
                                     f"{_f(t.wn[0])} -> {_f(t.wn[-1])} rad/s "
                                     f"({_f(_rel(t.wn), '+.1%')})")
        return v
    return test


def _toward_instability(case: str, dof: str) -> Callable[[Mapping[str, Locus]], Verdict]:
    def test(loci):
        L = loci[case]
        t = _oscillation(L, dof)
        d = float(t.eigenvalues.real[-1] - t.eigenvalues.real[0])
        ok = d > MOVE_TOL * t.wn[0]
        return Verdict(REPRODUCED if ok else NOT_REPRODUCED,
                       f"{t.label}: real part {_f(t.eigenvalues.real[0], '+.4f')} -> "
                       f"{_f(t.eigenvalues.real[-1], '+.4f')} 1/s")
    return test


def _damping_lower(case: str, dof: str) -> Callable[[Mapping[str, Locus]], Verdict]:
    def test(loci):
        L = loci[case]
        t = _oscillation(L, dof)
        z0, z1 = float(t.zeta[0]), float(t.zeta[-1])
        ok = z1 < z0 * (1.0 - 2 * MOVE_TOL)
        return Verdict(REPRODUCED if ok else NOT_REPRODUCED, _fmt_track(t, L.speeds))
    return test


def _little_damped(case: str, dof: str, limit: float = 0.1):
    def test(loci):
        L = loci[case]
        t = _oscillation(L, dof)
        zmax = float(np.nanmax(t.zeta))
        return Verdict(REPRODUCED if zmax < limit else NOT_REPRODUCED,
                       f"{t.label}: zeta {_f(np.nanmin(t.zeta))}-{_f(zmax)} "
                       f"(\"little damped\" read as < {limit})")
    return test


def _more_damped_than_hover(case: str, hover_case: str):
    def test(loci):
        L, H = loci[case], loci[hover_case]
        parts = []
        ok_damp = True
        for dof in ("pitch", "roll"):
            t, th = _oscillation(L, dof), _oscillation(H, dof)
            ok_damp &= bool(np.all(t.zeta > th.zeta + 1e-3))
            parts.append(f"{dof} zeta {_f(np.nanmin(t.zeta))}-{_f(np.nanmax(t.zeta))} "
                         f"(hover {_f(np.nanmax(th.zeta))})")
        right = max(float(np.max(t.eigenvalues.real)) for t in L.tracks)
        right_h = max(float(np.max(t.eigenvalues.real)) for t in H.tracks)
        who = max(L.tracks, key=lambda t: float(np.max(t.eigenvalues.real))).label
        ok_right = right <= right_h + MOVE_ABS
        parts.append(f"rightmost pole {_f(right, '+.3f')} 1/s ({who}; hover "
                     f"{_f(right_h, '+.3f')})")
        status = REPRODUCED if ok_damp and ok_right else PARTLY if ok_damp else NOT_REPRODUCED
        return Verdict(status, "; ".join(parts))
    return test


# ----------------------------------------------------------------------------- the claims
_GALILEO = ("Kirchhoff formulation: a constant wind is a Galilean change of frame, and every "
            "force depends on the airspeed only, so at a given airspeed (hover: zero) no pole "
            "can move with the wind (tested: the twelve hover poles agree to 1e-8 in any "
            "wind).")
_HOVER_AERO = ("At zero airspeed the aerodynamics has no linear term (cross-flow drag "
               "|v|v, fin forces and Munk moment are quadratic in the airspeed), so the full "
               "aerodynamics cannot move a hover pole either.")
_PAPER_HORIZONTAL = ("Paper formulation: the printed torque (Eq. 21) exceeds the rigid-body "
                     "one by m V x (omega x OC); at hover with V = V_w horizontal and a_x = 0 "
                     "this is only a yaw torque (-m a_z u_w p - m a_z v_w q), which nothing "
                     "feeds back: with exact inverses the u_w terms of Eq. 54 cancel "
                     "(n_pp m a_z = n_vp (m + b')) and the pendulums stay at "
                     "omega_theta = {w_theta:.3f}, omega_phi = {w_phi:.3f} rad/s.")
_PAPER_OWN_AERO = ("The paper's change must come from its own aerodynamic model (not "
                   "published), or from linearizing about a point that is not exactly at "
                   "zero airspeed.")
_AIRSPEED2 = ("At 2 m/s the fins and the hull cross-flow add damping to both pendulums, but "
              "the hull's Munk moment ((b' - a') eta_k V_a^2 = {munk:.1f} V_a^2 N m/rad in "
              "yaw) exceeds the fins' weathercock stiffness (|x_f| 1/2 rho S_f eta_f C_La "
              "sum n_y^2 V_a^2 = {fins:.1f} V_a^2): with no pendulum in yaw the model has a "
              "{div_name} ({div:+.3f} 1/s at 2 m/s), which the paper does not mention.")
_PAPER_SPEED = ("Paper formulation: the torque m V x (omega x OC) depends on the inertial "
                "speed V = 2 m/s + u_w, so a longitudinal wind changes the roll-yaw coupling; "
                "the pitch plane gets no such term (V along x, omega = q).")

CLAIMS = (
    Claim("2a", 2, "The longitudinal poles (Fig. 2a) are clearly insensitive", "fig2",
          _insensitive("fig2", "longitudinal"),
          {"kirchhoff": {REPRODUCED: _GALILEO + " " + _HOVER_AERO},
           "paper": {REPRODUCED: "Paper formulation: with a_x = 0 a longitudinal wind adds "
                                 "no pitch-plane term (Eq. 53 has only w_w). " + _HOVER_AERO}}),
    Claim("2b", 2, "the frequency of the roll oscillation increases with the wind speed "
          "(Fig. 2b)", "fig2", _frequency("fig2", "roll", +1),
          {"kirchhoff": {NOT_REPRODUCED: _GALILEO + " " + _HOVER_AERO},
           "paper": {NOT_REPRODUCED: _PAPER_HORIZONTAL + " " + _HOVER_AERO + " "
                     + _PAPER_OWN_AERO}}),
    Claim("3a", 3, "The lateral poles (Fig. 3b) do not show changes for the given wind speed "
          "range", "fig3", _insensitive("fig3", "lateral"),
          {"kirchhoff": {REPRODUCED: _GALILEO},
           "paper": {REPRODUCED: _PAPER_HORIZONTAL}}),
    Claim("3b", 3, "only the pitch oscillation frequency (Fig. 3a) is lowered when the wind "
          "speed increases", "fig3", _frequency("fig3", "pitch", -1),
          {"kirchhoff": {NOT_REPRODUCED: _GALILEO + " " + _HOVER_AERO},
           "paper": {NOT_REPRODUCED: "Paper formulation: a lateral wind couples the planes "
                     "(Eq. 57), but with exact inverses the coupling is one-way (pitch rate "
                     "drives yaw, -m a_z v_w q) and leaves the characteristic polynomial "
                     "unchanged. " + _HOVER_AERO + " " + _PAPER_OWN_AERO}}),
    Claim("3c", 3, "the pitch damping is very sensitive, with a tendency toward instability "
          "for higher wind speeds", "fig3", _toward_instability("fig3", "pitch"),
          {"kirchhoff": {NOT_REPRODUCED: _GALILEO},
           "paper": {NOT_REPRODUCED: "Paper formulation: only a vertical wind changes the "
                     "pendulum damping (Eq. 55, -n_qq m a_z w_w); a lateral one does not. The "
                     "paper attributes this to fin forces from a backward drift; at zero "
                     "airspeed there is none. " + _HOVER_AERO}}),
    Claim("4a", 4, "all of the poles have been globally taken to the left and are, thus, more "
          "damped [than at hover]", "fig4", _more_damped_than_hover("fig4", "fig2"),
          {"kirchhoff": {PARTLY: _AIRSPEED2},
           "paper": {PARTLY: _AIRSPEED2}}),
    Claim("4b", 4, "The effect on the longitudinal poles (Fig. 4a) is mostly to reduce the "
          "frequency of the pitch oscillation", "fig4", _frequency("fig4", "pitch", -1),
          {"kirchhoff": {NOT_REPRODUCED: _GALILEO},
           "paper": {NOT_REPRODUCED: _PAPER_SPEED}}),
    Claim("4c", 4, "the roll oscillation is still very little damped", "fig4",
          _little_damped("fig4", "roll"),
          {"kirchhoff": {REPRODUCED: "The fins give the roll pendulum little damping at 2 m/s "
                                     "(their roll arm is the 1.1 m fin radius)."},
           "paper": {REPRODUCED: "As for the Kirchhoff formulation: the fins give the roll "
                                 "pendulum little damping at 2 m/s."}}),
    Claim("4d", 4, "and the frequency [of the roll oscillation] is somewhat increased when "
          "increasing the wind speed", "fig4",
          _frequency_with_variant("fig4", "fig4_headwind", "roll", +1),
          {"kirchhoff": {NOT_REPRODUCED: _GALILEO},
           "paper": {REPRODUCED: _PAPER_SPEED + " For u_w > 0 (inertial speed rising) the "
                     "roll frequency rises; for a headwind (inertial speed falling) it falls "
                     "(case fig4_headwind), so the paper's wind was presumably u_w > 0."}}),
    Claim("5a", 5, "the lateral poles (Fig. 5b) are quite insensitive to wind (similar to the "
          "hovering case)", "fig5", _insensitive("fig5", "lateral"),
          {"kirchhoff": {REPRODUCED: _GALILEO},
           "paper": {REPRODUCED: "Paper formulation: with V = (2, v_w, 0) m/s the extra "
                     "torque m V x (omega x OC) adds only the one-way pitch-rate-to-yaw term "
                     "-m a_z v_w q; the lateral poles do not move."}}),
    Claim("5b", 5, "the pitch oscillation (Fig. 5a) is changed, exhibiting a slightly lower "
          "damping ratio [...] when the wind speed is increased", "fig5",
          _damping_lower("fig5", "pitch"),
          {"kirchhoff": {NOT_REPRODUCED: _GALILEO},
           "paper": {NOT_REPRODUCED: "Paper formulation: the lateral-wind term is one-way "
                     "(pitch rate drives yaw) and leaves the pitch pendulum unchanged."}}),
    Claim("5c", 5, "[the pitch oscillation exhibits] a lower frequency when the wind speed is "
          "increased", "fig5", _frequency("fig5", "pitch", -1),
          {"kirchhoff": {NOT_REPRODUCED: _GALILEO},
           "paper": {NOT_REPRODUCED: "Paper formulation: as for the damping, the one-way "
                     "pitch-to-yaw term leaves the pitch frequency unchanged."}}),
)


def _context(params, loci) -> dict:
    """Numbers the reasons quote, derived from the parameters (and the fig4 divergence)."""
    from .hover_analytic import hover_pendulum_frequencies

    w_theta, w_phi = hover_pendulum_frequencies(params)
    munk = (params.M_v[1, 1] - params.M_v[0, 0]) * params.eta_k
    ny2 = sum(math.sin(g) ** 2 for g in params.fin_angles)
    fins = (abs(params.fin_x) * 0.5 * params.rho * params.fin_area * params.fin_efficiency
            * params.fin_lift_slope * ny2)
    div, div_name = math.nan, "divergence"
    for by_case in loci.values():
        if "fig4" in by_case:
            t = max(by_case["fig4"].tracks, key=lambda t: t.eigenvalues.real[0])
            div, div_name = float(t.eigenvalues.real[0]), t.label
            break
    return {"w_theta": w_theta, "w_phi": w_phi, "munk": munk, "fins": fins, "div": div,
            "div_name": div_name}


def evaluate_claims(loci: Mapping[str, Mapping[str, Locus]], params=None) -> list[dict]:
    """Apply every claim to the loci of each formulation.

    Parameters
    ----------
    loci : mapping
        ``{formulation: {case key: Locus}}`` with at least the cases the claims name.
    params : AirshipParams, optional
        For the numbers the reasons quote (the AS800 default if omitted).

    Returns
    -------
    list of dict
        One per claim: ``key``, ``figure``, ``quote``, ``case`` and, per formulation,
        ``{"status", "measured", "why"}``. When no reason was written for the outcome found,
        ``why`` says so.
    """
    from ..parameters.airship import AirshipParams

    ctx = _context(params if params is not None else AirshipParams.as800(), loci)
    rows = []
    for c in CLAIMS:
        row = {"key": c.key, "figure": c.figure, "quote": c.quote, "case": c.case,
               "results": {}}
        for form, by_case in loci.items():
            v = c.test(by_case)
            why = c.why.get(form, {}).get(v.status)
            if why is None:
                why = ("(outcome not anticipated by the written analysis; see the measured "
                       "values)")
            row["results"][form] = {"status": v.status, "measured": v.measured,
                                    "why": why.format(**ctx)}
        rows.append(row)
    return rows


def claims_table(rows: list[dict], formulations=("kirchhoff", "paper")) -> str:
    """Markdown: one row per claim, the verdict and measurement per formulation, the reason."""
    head = "| claim | paper (Sec. IV) | " + " | ".join(
        f"{f} + full aero" for f in formulations) + " | why |"
    lines = [head, "|" + "---|" * (3 + len(formulations))]
    for r in rows:
        cells = []
        whys = []
        for f in formulations:
            res = r["results"][f]
            cells.append(f"**{res['status']}**: {res['measured']}")
            whys.append(f"*{f}*: {res['why']}")
        # Merge identical reasons.
        if len({r["results"][f]["why"] for f in formulations}) == 1:
            whys = [r["results"][formulations[0]]["why"]]
        lines.append(f"| Fig. {r['key']} | \"{r['quote']}\" | " + " | ".join(cells) + " | "
                     + " ".join(whys) + " |")
    return "\n".join(lines) + "\n"
