"""Model-predictive control on the project's own model (real-time iteration, OSQP)."""

from .controller import VARIANTS, MPCConfig, MPCController, riccati_terminal

__all__ = ["MPCConfig", "MPCController", "VARIANTS", "riccati_terminal"]
