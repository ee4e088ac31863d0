"""Named evaluation suites: fixed seeds and winds, stratified by wind speed.

A suite is a list of :class:`EpisodeSpec`: the reset seed (initial offset, heading, drift) and
the wind, drawn once from the suite's own seed so that every agent meets exactly the same
episodes. Wind speeds are stratified: the range ``[0, wind_max]`` is split into ``n_bins``
equal bins and each bin gets the same number of episodes, with speeds spread uniformly inside
the bin. Each bin is also reported as a fraction of the holdable envelope (the largest
headwind the station-keeping trim can hold).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["SUITES", "EpisodeSpec", "make_suite", "wind_bins"]

#: name -> (episodes, wind bins, suite seed)
SUITES = {"smoke": (10, 5, 1000), "small": (100, 5, 2000), "full": (1000, 5, 3000)}


@dataclass(frozen=True)
class EpisodeSpec:
    """One evaluation episode."""

    index: int
    seed: int
    wind_ned: tuple
    wind_speed: float
    wind_bin: int


def wind_bins(wind_max: float, n_bins: int) -> np.ndarray:
    """Bin edges (n_bins + 1,) of the horizontal wind speed, m/s."""
    return np.linspace(0.0, float(wind_max), int(n_bins) + 1)


def make_suite(name: str, wind_max: float = 5.0, wind_vertical_max: float = 0.5
               ) -> list[EpisodeSpec]:
    """The episodes of suite ``name`` (``"smoke"``, ``"small"`` or ``"full"``).

    Raises
    ------
    ValueError
        For an unknown suite name or a negative wind bound.
    """
    if name not in SUITES:
        raise ValueError(f"unknown suite {name!r}; choose from {sorted(SUITES)}")
    if not (np.isfinite(wind_max) and wind_max >= 0 and wind_vertical_max >= 0):
        raise ValueError("wind_max and wind_vertical_max must be finite and >= 0")
    n, n_bins, suite_seed = SUITES[name]
    rng = np.random.default_rng(suite_seed)
    edges = wind_bins(wind_max, n_bins)
    per_bin = n // n_bins
    specs = []
    for b in range(n_bins):
        # stratified inside the bin: one speed per equal sub-interval, jittered
        u = (np.arange(per_bin) + rng.random(per_bin)) / per_bin
        speeds = edges[b] + u * (edges[b + 1] - edges[b])
        dirs = rng.uniform(-np.pi, np.pi, per_bin)
        vert = rng.uniform(-wind_vertical_max, wind_vertical_max, per_bin)
        for s, d, v in zip(speeds, dirs, vert, strict=True):
            i = len(specs)
            specs.append(EpisodeSpec(index=i, seed=suite_seed + i,
                                     wind_ned=(float(s * np.cos(d)), float(s * np.sin(d)),
                                               float(v)),
                                     wind_speed=float(s), wind_bin=b))
    return specs
