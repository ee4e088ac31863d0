"""airship_gym: reinforcement learning and control research on robotic airships.

The nonlinear airship model of Azinheira, de Paiva & Bueno, "Influence of Wind Speed on Airship
Dynamics" (JGCD 25(6), 2002), Eq. 23, for the AURORA project's AS800, with a constant wind in
NED, vectored thrust, a tail motor and X fins.
"""

from . import envs  # noqa: F401  (registers the Gymnasium ids)
from .dynamics import ACTION_NAMES, STATE_NAMES, AirshipModel
from .parameters.airship import AirshipParams, lamb_factors
from .simulation.simulator import Simulator
from .simulation.wind import ConstantWind, NoWind

__version__ = "0.1.0"

__all__ = ["ACTION_NAMES", "STATE_NAMES", "AirshipModel", "AirshipParams", "ConstantWind",
           "NoWind", "Simulator", "lamb_factors", "__version__"]
