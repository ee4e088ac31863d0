"""Time simulation of the model: the RK4 :class:`Simulator` and the wind it flies in.

:mod:`~airship_gym.simulation.simulator` integrates :mod:`airship_gym.dynamics`;
:mod:`~airship_gym.simulation.wind` holds the constant wind, Dryden turbulence and gusts (with
the compiled kernels the environments step).
"""

from .simulator import DEFAULT_SUBSTEP, MAX_SUBSTEP, MAX_SUBSTEPS, Simulator, substeps_for
from .wind import (
    ConstantWind,
    DrydenTurbulence,
    Gust,
    GustDistribution,
    NoWind,
    dryden_low_altitude,
    gusts_from_spec,
    turbulence_from_spec,
)

__all__ = ["DEFAULT_SUBSTEP", "MAX_SUBSTEP", "MAX_SUBSTEPS", "ConstantWind", "DrydenTurbulence",
           "Gust", "GustDistribution", "NoWind", "Simulator", "dryden_low_altitude",
           "gusts_from_spec", "substeps_for", "turbulence_from_spec"]
