"""Pole-locus figures (matplotlib is optional: it is imported inside the functions)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ..util.io import atomic_write_text
from ..util.plotting import atomic_savefig
from .loci import Locus

__all__ = ["plot_loci", "atomic_write_text", "atomic_savefig"]


def _panel(ax, locus: Locus, group: str, norm, cmap) -> None:
    speeds = locus.speeds
    labels = {}
    for t in locus.tracks:
        if t.group != group:
            continue
        ev = t.eigenvalues
        if t.neutral:
            ax.plot(ev.real, np.abs(ev.imag), "x", color="0.6", ms=4, zorder=1)
            continue
        if not t.upper:
            continue
        ax.plot(ev.real, ev.imag, "-", color="0.8", lw=0.8, zorder=1)
        ax.scatter(ev.real, ev.imag, c=speeds, cmap=cmap, norm=norm, s=16, zorder=2,
                   edgecolors="none")
        # Label each mode once, at the strongest wind (the zero-wind poles crowd the origin).
        labels.setdefault(t.label, (ev.real[-1], ev.imag[-1]))
    # Stagger the labels of poles on the real axis so that neighbours stay readable.
    on_axis = sorted((xy[0], name) for name, xy in labels.items() if abs(xy[1]) < 1e-9)
    offset = {name: 4 + 9 * (i % 3) for i, (_, name) in enumerate(on_axis)}
    for name, (x, y) in labels.items():
        ax.annotate(name, (x, y), textcoords="offset points", xytext=(3, offset.get(name, 4)),
                    fontsize=7, color="0.2")
    # Poles that do not move would be autoscaled to a span of round-off: keep a span of at
    # least a tenth of the largest frequency in the panel.
    ev = np.concatenate([t.eigenvalues for t in locus.tracks if t.group == group] or
                        [np.zeros(1)])
    ymax = max(float(np.abs(ev.imag).max()), 0.2)
    half = 0.05 * ymax
    ax.set_xlim(min(float(ev.real.min()) - half, -half), max(float(ev.real.max()) + half, half))
    ax.set_ylim(-0.05 * ymax, 1.1 * ymax)
    ax.axvline(0.0, color="0.5", lw=0.6)
    ax.axhline(0.0, color="0.5", lw=0.6)
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(6))
    ax.set_xlabel("Re (1/s)")
    ax.set_ylabel("Im (rad/s)")
    ax.grid(True, lw=0.3, alpha=0.5)


def plot_loci(loci: Mapping[str, Locus], path: str | Path, title: str | None = None,
              dpi: int = 100) -> Path:
    """Pole loci of one case for one or more formulations, written as a PNG.

    One row per entry of ``loci`` (label -> :class:`~airship_gym.analysis.loci.Locus`), two
    columns: longitudinal and lateral modes (by the eigenvector's dominant degree of freedom
    at the first speed where the mode is not neutral). Markers are coloured by wind speed;
    each mode is labelled at the strongest wind; only the upper half plane is drawn (the
    poles come in conjugate pairs); neutral poles are grey crosses.

    Returns the path written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    if not loci:
        raise ValueError("loci is empty")
    smax = max(float(L.speeds.max()) for L in loci.values())
    norm = Normalize(0.0, smax if smax > 0 else 1.0)
    cmap = plt.get_cmap("viridis")
    n = len(loci)
    fig, axes = plt.subplots(n, 2, figsize=(10, 3.6 * n + 0.6), squeeze=False,
                             constrained_layout=True)
    for row, (label, L) in enumerate(loci.items()):
        for col, group in enumerate(("longitudinal", "lateral")):
            ax = axes[row, col]
            _panel(ax, L, group, norm, cmap)
            ax.set_title(f"{label}: {group} modes", fontsize=9)
    sm = ScalarMappable(norm=norm, cmap=cmap)
    fig.colorbar(sm, ax=axes, shrink=0.8, label="wind speed (m/s)")
    if title:
        fig.suptitle(title, fontsize=10)
    atomic_savefig(fig, path, dpi=dpi)
    plt.close(fig)
    return Path(path)
