"""Airship parameters and their uncertainty, the start of the data flow.

:mod:`~airship_gym.parameters.airship` (:class:`AirshipParams`, read from
``airship_gym/data/as800.yaml`` with a provenance tag per value) and
:mod:`~airship_gym.parameters.uncertainty` (:class:`ParameterDistribution`, the airship drawn
from its uncertainty). The layers above: :mod:`airship_gym.dynamics` (the model of Eq. 23),
:mod:`airship_gym.simulation` (RK4 simulator and wind), :mod:`airship_gym.analysis`,
:mod:`airship_gym.envs`, and the ``agents`` package.
"""

from .airship import AirshipParams, lamb_factors, skew
from .uncertainty import HEAVINESS, ParameterDistribution

__all__ = ["HEAVINESS", "AirshipParams", "ParameterDistribution", "lamb_factors", "skew"]
