"""Trim, linearization and open-loop poles of the airship model (the seed paper's Sec. III-IV).

- :mod:`.trim`: equilibria (hover drifting with the wind, straight flight at an airspeed,
  station keeping) and the station-keeping envelope;
- :mod:`.feasibility`: whether a station-keeping trim exists within the actuator limits, and
  by how much it misses;
- :mod:`.linearize`: ``A``, ``B`` by central differences of the model's own right-hand side,
  and the longitudinal / lateral subsystems of Eqs. 30-31;
- :mod:`.modes`: poles with natural frequency, damping ratio and a name from the eigenvector;
- :mod:`.hover_analytic`: the paper's closed forms, Eqs. 44-57, exact and approximate;
- :mod:`.loci`, :mod:`.report`, :mod:`.study`: the wind sweeps of the paper's Figs. 2-5 and
  of station keeping, and the check of the paper's claims (``scripts/poles.py``).

This package depends on the dynamics only (no gymnasium, no plotting at import).
"""

from .feasibility import Feasibility, trim_feasibility
from .hover_analytic import (
    HOVER_COUPLED_STATES,
    hover_coupled,
    hover_inverse_approx,
    hover_lateral_approx,
    hover_lateral_exact,
    hover_longitudinal_approx,
    hover_longitudinal_exact,
    hover_mass_matrices,
    hover_pendulum_frequencies,
    pitch_polynomial_eq55,
    roll_polynomial_eq56,
)
from .linearize import (
    LATERAL_INDEX,
    LATERAL_STATES,
    LONGITUDINAL_INDEX,
    LONGITUDINAL_STATES,
    controllable_rank,
    coupling,
    lateral,
    linearize,
    longitudinal,
)
from .loci import CASES, Locus, sweep
from .modes import Mode, mode_table, modes, poles
from .trim import (
    TrimResult,
    envelope_trim,
    max_holdable_wind,
    trim_hover,
    trim_level_flight,
    trim_station_keeping,
    wind_from_relative_direction,
)

__all__ = [
    "CASES", "Feasibility", "HOVER_COUPLED_STATES", "LATERAL_INDEX", "LATERAL_STATES",
    "LONGITUDINAL_INDEX",
    "LONGITUDINAL_STATES", "Locus", "Mode", "TrimResult", "controllable_rank", "coupling",
    "envelope_trim",
    "hover_coupled", "hover_inverse_approx", "hover_lateral_approx", "hover_lateral_exact",
    "hover_longitudinal_approx", "hover_longitudinal_exact", "hover_mass_matrices",
    "hover_pendulum_frequencies", "lateral", "linearize", "longitudinal", "max_holdable_wind",
    "mode_table", "modes", "pitch_polynomial_eq55", "poles", "roll_polynomial_eq56", "sweep",
    "trim_feasibility", "trim_hover", "trim_level_flight", "trim_station_keeping",
    "wind_from_relative_direction",
]
