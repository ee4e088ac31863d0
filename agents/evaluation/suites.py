"""Named evaluation suites: fixed seeds and winds, stratified by wind speed.

``smoke``, ``small`` and ``full`` fly the env's airship in its (constant) mean wind. Two more
ask for robustness:

- ``mismatch``: the same episodes on airships the policy was not tuned to: a fixed, named set
  (:func:`mismatch_airships`: the four corners heaviness +/-10 % with ``a_z`` +/-10 %, inertias
  +/-20 %, drag +/-30 %, Munk and fin efficiency +/-20 %) and 20 draws of the parameter
  distribution, each airship on 20 episodes of ``small`` (4 per wind bin); 640 episodes;
- ``turbulence``: the 100 ``small`` episodes in the handbook Dryden turbulence of each
  episode's mean wind, and the same again with a 1-cosine gust each (amplitude 0.5-2 m/s,
  rise 2-10 s, from 30-80 s, held 5-30 s, drawn from the suite's seed); 200 episodes.

Each episode can be marked with the trim feasibility of its airship in its mean wind
(:func:`with_feasibility`, :func:`airship_gym.analysis.feasibility.classify`):
``"feasible"`` (a station-keeping trim within the airship's actuator limits),
``"reversible_only"`` (only with the ``"reversible"`` actuator-limit variant) or
``"infeasible"``; the evaluation reports score the feasible cases apart.

A suite is a list of :class:`EpisodeSpec`: the reset seed (initial offset, heading, drift) and
the wind, drawn once from the suite's own seed so that every agent meets exactly the same
episodes. Wind speeds are stratified: the range ``[0, wind_max]`` is split into ``n_bins``
equal bins and each bin gets the same number of episodes, with speeds spread uniformly inside
the bin. Each bin is also reported as a fraction of the holdable envelope (the largest
headwind the station-keeping trim can hold).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

__all__ = ["SUITES", "EpisodeSpec", "feasible_under", "make_suite", "mismatch_airships",
           "wind_bins", "with_feasibility"]

#: name -> (episodes, wind bins, suite seed); ``mismatch`` and ``turbulence`` are built on
#: ``small``.
SUITES = {"smoke": (10, 5, 1000), "small": (100, 5, 2000), "full": (1000, 5, 3000),
          "mismatch": (640, 5, 2000), "turbulence": (200, 5, 2000)}
#: Seed of the 20 airships drawn for ``mismatch`` and of the gusts of ``turbulence``.
ROBUST_SUITE_SEED = 4000
#: Episodes of ``small`` each ``mismatch`` airship flies: 4 per wind bin.
_MISMATCH_EPISODES = tuple(b * 20 + k for b in range(5) for k in (0, 5, 10, 15))


@dataclass(frozen=True)
class EpisodeSpec:
    """One evaluation episode."""

    index: int
    seed: int
    wind_ned: tuple
    wind_speed: float
    wind_bin: int
    #: Name of the airship (``mismatch``) and its parameters (None: the env's own).
    airship: str = "nominal"
    params: object = None
    #: Turbulence (the env's ``turbulence`` forms) and gust (``Gust``) of the episode.
    turbulence: object = None
    gust: object = None
    #: Condition label of ``turbulence`` (``"turbulence"`` or ``"turbulence+gust"``).
    condition: str = "calm"
    #: Trim feasibility of the airship in the mean wind (:func:`with_feasibility`):
    #: ``"feasible"``, ``"reversible_only"``, ``"infeasible"``, or None (not computed, or
    #: unknown: an airship drawn by the env).
    feasibility: str | None = None


def feasible_under(feasibility: str | None, actuator_limits: str | None = None) -> bool | None:
    """Whether a case of class ``feasibility`` has a trim with the env's ``actuator_limits``
    (None: the airship's own; ``"reversible"``: the variant); None if the class is."""
    if feasibility is None:
        return None
    if actuator_limits is None:
        return feasibility == "feasible"
    if actuator_limits == "reversible":
        return feasibility in ("feasible", "reversible_only")
    raise ValueError(f"actuator_limits must be None or 'reversible' to judge feasibility, got "
                     f"{actuator_limits!r}")


def with_feasibility(specs, params=None, randomize: bool = False, progress: bool = False
                     ) -> list[EpisodeSpec]:
    """``specs`` with :attr:`EpisodeSpec.feasibility` set from the episode's airship
    (``spec.params``, else ``params``, else the AS800) and its mean wind
    (:func:`airship_gym.analysis.feasibility.classify`, cached per airship and wind).
    With ``randomize`` (the env draws the airship) episodes without ``spec.params`` stay
    None."""
    from airship_gym import AirshipParams
    from airship_gym.analysis.feasibility import classify

    base = params if params is not None else AirshipParams.as800()
    it = specs
    if progress:
        from tqdm.auto import tqdm

        it = tqdm(specs, desc="trim feasibility", unit="case", leave=False)
    out = []
    for s in it:
        if s.params is None and randomize:
            out.append(replace(s, feasibility=None))
            continue
        p = s.params if s.params is not None else base
        out.append(replace(s, feasibility=classify(p, s.wind_ned)))
    return out


def wind_bins(wind_max: float, n_bins: int) -> np.ndarray:
    """Bin edges (n_bins + 1,) of the horizontal wind speed, m/s."""
    return np.linspace(0.0, float(wind_max), int(n_bins) + 1)


def mismatch_airships(base=None, draws: int = 20) -> dict:
    """The named airships of the ``mismatch`` suite (name -> ``AirshipParams``).

    The four heaviness/``a_z`` corners (``heavy``/``light``: heaviness +/-0.10;
    ``az+``/``az-``: ``a_z`` x 1.1 / 0.9), inertias x 1.2 / 0.8, axial and cross-flow drag
    x 1.3 / 0.7, Munk efficiency x 1.2 / 0.8, fin efficiency x 1.2 / 0.8, and ``draws``
    airships of
    :class:`~airship_gym.parameters.uncertainty.ParameterDistribution` (``draw01``...), seeded
    :data:`ROBUST_SUITE_SEED`.
    """
    from airship_gym import AirshipParams
    from airship_gym.parameters.uncertainty import ParameterDistribution

    p = base if base is not None else AirshipParams.as800()
    out = {}
    for h_name, h in (("heavy", 0.10), ("light", -0.10)):
        for a_name, k in (("az+", 1.1), ("az-", 0.9)):
            out[f"{h_name}_{a_name}"] = p.replace(a_z=p.a_z * k).with_heaviness(h)
    for sign, k in (("+", 1.2), ("-", 0.8)):
        out[f"inertia{sign}20"] = p.replace(J_x=p.J_x * k, J_y=p.J_y * k, J_z=p.J_z * k)
    for sign, k in (("+", 1.3), ("-", 0.7)):
        out[f"drag{sign}30"] = p.replace(C_D0=p.C_D0 * k, eta_Cdc=p.eta_Cdc * k)
    for sign, k in (("+", 1.2), ("-", 0.8)):
        out[f"munk{sign}20"] = p.replace(eta_k=p.eta_k * k)
    for sign, k in (("+", 1.2), ("-", 0.8)):
        out[f"fins{sign}20"] = p.replace(fin_efficiency=p.fin_efficiency * k)
    dist = ParameterDistribution.from_file(base=p)
    rng = np.random.default_rng(ROBUST_SUITE_SEED)
    for i in range(draws):
        out[f"draw{i + 1:02d}"] = dist.sample(rng)
    return out


def make_suite(name: str, wind_max: float = 5.0, wind_vertical_max: float | None = None
               ) -> list[EpisodeSpec]:
    """The episodes of suite ``name`` (``"smoke"``, ``"small"`` or ``"full"``).

    ``wind_vertical_max`` (m/s) defaults to the environment's own
    (:class:`airship_gym.envs.sampling.EpisodeConfig`, 0.5 m/s): the suites blow the vertical
    wind the training drew.

    Raises
    ------
    ValueError
        For an unknown suite name or a negative wind bound.
    """
    if name not in SUITES:
        raise ValueError(f"unknown suite {name!r}; choose from {sorted(SUITES)}")
    if wind_vertical_max is None:
        from airship_gym.envs.sampling import EpisodeConfig

        wind_vertical_max = EpisodeConfig.wind_vertical_max
    if not (np.isfinite(wind_max) and wind_max >= 0 and np.isfinite(wind_vertical_max)
            and wind_vertical_max >= 0):
        raise ValueError("wind_max and wind_vertical_max must be finite and >= 0")
    if name == "mismatch":
        base = make_suite("small", wind_max, wind_vertical_max)
        specs = []
        for airship, params in mismatch_airships().items():
            for j in _MISMATCH_EPISODES:
                specs.append(replace(base[j], index=len(specs), airship=airship,
                                     params=params))
        return specs
    if name == "turbulence":
        from airship_gym.simulation.wind import GustDistribution

        base = make_suite("small", wind_max, wind_vertical_max)
        gusts = GustDistribution(amplitude=(0.5, 2.0), rise_time=(2.0, 10.0),
                                 start_time=(30.0, 80.0), hold_time=(5.0, 30.0))
        rng = np.random.default_rng(ROBUST_SUITE_SEED)
        specs = [replace(e, turbulence=1.0, condition="turbulence") for e in base]
        for e in base:
            g = gusts.draw(rng.random(gusts.N_UNIFORMS))
            specs.append(replace(e, index=len(specs), turbulence=1.0, gust=g,
                                 condition="turbulence+gust"))
        return specs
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
