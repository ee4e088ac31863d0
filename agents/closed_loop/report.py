"""The closed-loop check's report: the summary table of each wind and the pole maps."""

from __future__ import annotations

import numpy as np

from .check import DECAY_RATE_MIN, DELAY_MAX_STEPS, GAIN_MARGIN_REQUIRED, ZETA_MIN


def _old_cell(p: dict, dof: str) -> str:
    """The former rule's ``dof`` damping comparison: closed-loop mode against the open loop
    held at the equilibrium."""
    old = p.get("old_rule", {}).get("criteria", [])
    c = next((c for c in old if c["name"] == f"{dof} damping"), None)
    if c is None:
        return "-"
    cm, om = c["closed_loop_mode"], c["open_loop_mode"]
    if cm is None or om is None:
        return "not evaluable"
    s = cm["s"]
    return (f"{cm['zeta']:.3f} ({s[0]:.2f}{s[1]:+.2f}j) vs {om['zeta']:.3f}"
            f"{'' if c['passed'] else ' FAIL'}")


def _gain_cell(gm: dict | None) -> str:
    if gm is None:
        return "-"
    if gm["low"] is None:
        return "unstable at 1"
    lo = f"{gm['low']:.2f}" + ("" if not gm["low_at_scan_limit"] else " (scan end)")
    hi = (f">= {gm['high']:g}" if gm["high_at_scan_limit"] else f"{gm['high']:.2f}")
    return f"{lo} - {hi}"


def _delay_cell(dm: dict | None) -> str:
    if dm is None:
        return "-"
    if dm["steps"] is None:
        return "unstable at 0"
    return (">= " if dm["at_limit"] else "") + f"{dm['steps']} ({dm['seconds']:.1f} s)"


def _crit_value(p: dict, name: str) -> str:
    c = next((c for c in p.get("criteria", []) if c["name"] == name), None)
    if c is None:
        return "-"
    if c["value"] is None:
        return "no oscillation"
    m = c["mode"] or {}
    if name == "decay":
        cell = f"{c['value']:.3f} ({m.get('dof')})"
    else:
        cell = f"{c['value']:.3f} ({m.get('dof')}, {abs(m['s'][1]):.2f} rad/s)"
    return cell + ("" if c["passed"] else " FAIL")


#: The columns of :func:`summary_table`.
TABLE_COLUMNS = ("wind", "status", f"slowest mode Re s (1/s), <= -{DECAY_RATE_MIN:g}",
                 f"least damped oscillation zeta, >= {ZETA_MIN:g}", "gain margin k", "6 dB",
                 "delay margin, steps",
                 "old rule", "old: pitch CL vs OL held", "old: roll CL vs OL held",
                 "offset (m)", "residual", "lin. error (tenth)", "LQR status", "meaning",
                 "notes")


#: What the table says, in one line (printed under it).
TABLE_LEGEND = (
    f"Pass: every mode but the calm-air heading symmetry decays with Re s <= "
    f"-{DECAY_RATE_MIN:g} 1/s (time constant <= {1 / DECAY_RATE_MIN:.0f} s) and every "
    f"oscillatory mode has damping ratio >= {ZETA_MIN:g} (MIL-F-8785C phugoid, Level 1). "
    f"Gain margin: the range of k, the controller's feedback scaled by k about the "
    f"equilibrium, over which the loop stays stable (6 dB: it covers "
    f"[{GAIN_MARGIN_REQUIRED[0]:g}, {GAIN_MARGIN_REQUIRED[1]:g}]). Delay margin: the extra "
    f"whole steps of command delay it stays stable with (up to {DELAY_MAX_STEPS}). Old rule "
    "(information): every pole stable and pitch and roll better damped than the open loop "
    "held at the equilibrium.")


def summary_table(report: dict) -> str:
    """Markdown table: one row per wind, the columns :data:`TABLE_COLUMNS`: the status by the
    pass rule, the values of its two criteria, the gain and delay margins, the former rule's
    verdict and comparisons (information), the equilibrium's offset and residual, the
    linearization error, the LQR's status, a plain-words meaning and the reasons; then the
    counts and :data:`TABLE_LEGEND`."""
    lines = ["| " + " | ".join(TABLE_COLUMNS) + " |",
             "|---|---|---|---|---|---|---|---|---|---|---:|---:|---:|---|---|---|"]
    for e in report["cases"]:
        p = e["policy"]
        lq = e.get("lqr")
        gm = p.get("gain_margin")
        six = "-" if gm is None else ("yes" if gm["covers_required"] else "no")
        lines.append(
            f"| {e['direction']} {e['speed']:g} m/s | {p['status']} | "
            f"{_crit_value(p, 'decay')} | {_crit_value(p, 'damping')} | {_gain_cell(gm)} | "
            f"{six} | {_delay_cell(p.get('delay_margin'))} | "
            f"{p.get('old_rule', {}).get('status', '-')} | {_old_cell(p, 'pitch')} | "
            f"{_old_cell(p, 'roll')} | {p['offset']:.2f} | {p['residual']:.1e} | "
            f"{p['linearization_rms_error']:.1e} ({p['linearization_rms_error_tenth']:.1e}) | "
            f"{'-' if lq is None else lq['status']} | {p.get('meaning', '-')} | "
            f"{'; '.join(p['reasons']) or '-'} |")
    s = report["summary"]
    lines.append("")
    lines.append(f"{s['passed']} pass ({s.get('passed_with_6db', 0)} of them with 6 dB of gain "
                 f"margin), {s['failed']} fail, {s['saturated']} saturated, "
                 f"{s.get('no_equilibrium', 0)} without equilibrium, of {s['winds']} winds; "
                 f"the old rule passed {s.get('old_rule_passed', '-')}.")
    lines.append("")
    lines.append(TABLE_LEGEND)
    return "\n".join(lines) + "\n"


def plot_pole_maps(report: dict, path, window=(-2.0, 0.8, 3.2)) -> None:
    """Pole maps: one row per wind direction, columns open loop / policy / LQR, markers
    coloured by wind speed (calm air in every row). Upper half plane, zoomed to
    ``Re s in [window[0], window[1]]``, ``Im s <= window[2]``; poles outside are counted."""
    from airship_gym.util.plotting import atomic_savefig, pyplot

    plt = pyplot()
    dirs = []
    for e in report["cases"]:
        if e["direction"] not in dirs and e["direction"] != "calm":
            dirs.append(e["direction"])
    dirs = dirs or ["calm"]
    sets = [("open_loop", "open loop (trim)"), ("policy", report.get("policy", "policy")),
            ("lqr", "LQR")]
    sets = [s for s in sets if any(s[0] in e for e in report["cases"])]
    fig, axes = plt.subplots(len(dirs), len(sets), figsize=(4.3 * len(sets), 3.3 * len(dirs)),
                             squeeze=False, sharex=True, sharey=True)
    vmax = max([e["speed"] for e in report["cases"]] + [1e-9])
    cmap = plt.get_cmap("viridis")
    lo, hi, top = window
    for r, d in enumerate(dirs):
        for c, (key, title) in enumerate(sets):
            ax = axes[r, c]
            hidden = 0
            for e in report["cases"]:
                if e["direction"] not in (d, "calm") or key not in e:
                    continue
                P = np.array(e[key]["poles"]).reshape(-1, 2)
                inside = (P[:, 0] >= lo) & (P[:, 0] <= hi) & (P[:, 1] >= -1e-9) & (P[:, 1] <= top)
                hidden += int(np.sum((P[:, 1] >= -1e-9) & ~inside))
                ax.scatter(P[inside, 0], P[inside, 1], s=22, color=cmap(e["speed"] / vmax),
                           marker="x" if key == "open_loop" else "o", linewidths=1.2)
            ax.axvline(0, color="k", lw=0.7)
            ax.set_xlim(lo, hi)
            ax.set_ylim(-0.1, top)
            ax.grid(alpha=0.3)
            ax.set_title(f"{title}, {d}" + (f" [{hidden} off view]" if hidden else ""),
                         fontsize=9)
            if r == len(dirs) - 1:
                ax.set_xlabel("Re s (1/s)")
            if c == 0:
                ax.set_ylabel("Im s (rad/s)")
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(0, vmax))
    fig.colorbar(sm, ax=axes.ravel().tolist(), label="wind speed (m/s)", shrink=0.8)
    atomic_savefig(fig, path)
    plt.close(fig)
