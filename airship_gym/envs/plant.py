"""The station-keeping environment's deterministic model, as a plant on a state vector.

:class:`EnvPlant` is what the environment computes in one control step, with the sensor noise,
the turbulence and the gusts off and the mean wind held: the same compiled step
(:func:`airship_gym.envs.kernels.step_core`) and observation
(:func:`~airship_gym.envs.kernels.measure_into`) the environments run, on a plant state that
holds every state the environment keeps beside the airship's 12, in this order when their
option is on:

==========================  ====  ==========================================================
slot                        size  present with
==========================  ====  ==========================================================
``airship``                 12    always: NED position, Euler angles, body velocities, rates
``actuator``                7     ``actuators`` not ideal, or ``observe_actuators`` (ideal
                                  but observed: the command applied in the last step)
``delayed command``         7     ``command_delay``
``integrator``              3     ``integrator`` (the ``v1`` observation)
``disturbance observer``    6     ``observe_disturbance`` (its model: the AS800 as shipped,
                                  the airship the policies train on, whatever ``params``)
==========================  ====  ==========================================================

Controllers and analyses (the closed-loop check, a model-based controller's prediction) use it
instead of the environment's private row layout. The airship is ``params``' with its thrust
gains 1; the random number state is never drawn.
"""

from __future__ import annotations

import numpy as np

from ..parameters.airship import AirshipParams
from . import kernels as K
from .actions import physical_to_action
from .station_keeping import INTEGRATOR_CLAMP, StationKeepingEnv

__all__ = ["PLANT_KWARGS", "EnvPlant"]

#: Environment arguments that shape the deterministic plant; the rest (noise, turbulence, gusts,
#: randomization, rewards) is held still or does not enter one step's state.
PLANT_KWARGS = ("actuators", "command_delay", "integrator", "observe_actuators",
                "observe_disturbance")


class EnvPlant:
    """One control step and the observation of a station-keeping env configuration.

    Parameters
    ----------
    env_kwargs : dict, optional
        Arguments of :class:`~airship_gym.envs.StationKeepingEnv`; only those in
        :data:`PLANT_KWARGS` are used (see :meth:`plant_kwargs`).
    params : AirshipParams, optional
        The airship flown (the AS800 as shipped if omitted).
    formulation : str
        ``"kirchhoff"`` or ``"paper"`` (see :class:`~airship_gym.AirshipModel`).
    dt : float
        Control period, s.
    wind_ned : array_like, shape (3,)
        The mean wind held over the step, m/s, NED.
    station : array_like, shape (3,)
        The station, NED, m.

    Examples
    --------
    >>> import numpy as np
    >>> from airship_gym.envs.plant import EnvPlant
    >>> plant = EnvPlant({"integrator": True}, wind_ned=(-2.0, 0.0, 0.0))
    >>> plant.slots
    (('airship', 12), ('integrator', 3))
    >>> x1 = plant.step(np.zeros(plant.n_state), np.zeros(7))
    >>> x1.shape, plant.observe(x1, np.zeros(7)).shape
    ((15,), (24,))
    """

    def __init__(self, env_kwargs: dict | None = None, params: AirshipParams | None = None,
                 formulation: str = "kirchhoff", dt: float = 0.1, wind_ned=(0.0, 0.0, 0.0),
                 station=(0.0, 0.0, 0.0)) -> None:
        if env_kwargs is not None and not isinstance(env_kwargs, dict):
            raise TypeError(f"env_kwargs must be a dict or None, got {type(env_kwargs).__name__}")
        kw = self.plant_kwargs(env_kwargs)
        env = StationKeepingEnv(params=params, formulation=formulation, dt=dt, **kw)
        self.env_kwargs = kw
        self.model = env.model
        self.dt = env.dt
        self.obs_dim = int(env.obs_dim)
        self.obs_names = tuple(env.obs_names)
        self.action_low, self.action_high = env.model.action_low, env.model.action_high
        slots = [(K.E_X, 12, "airship")]
        if (env.actuators is not None and not env.actuators.ideal) or env.observe_actuators:
            slots.append((K.E_ACT, 7, "actuator"))
        if env.command_delay:
            slots.append((K.E_DELAY, 7, "delayed command"))
        if env.integrator:
            slots.append((K.E_INT, 3, "integrator"))
        if env.observe_disturbance:
            slots.append((K.E_DOB, K.N_DISTURBANCE, "disturbance observer"))
        self._slots = slots
        C = env._C
        if env.observe_disturbance:  # the observer's model: the AS800 the policies train on
            C = C.copy()
            nominal = StationKeepingEnv(formulation=formulation, dt=dt, **kw)._C
            C[K.C_PNOM:K.C_PNOM + K.P_SIZE] = nominal[K.C_PNOM:K.C_PNOM + K.P_SIZE]
            C.setflags(write=False)
        self._C = C
        self._P = np.ascontiguousarray(env.model.P)
        self._R = np.zeros(1, dtype=np.uint64)
        self._work = np.zeros(K.WORK_SHAPE)
        self._row = np.zeros(K.E_SIZE)
        self._row[K.E_GAIN:K.E_GAIN + 2] = 1.0
        self.station = station
        self.wind = wind_ned

    # ------------------------------------------------------------------ configuration
    @staticmethod
    def plant_kwargs(env_kwargs: dict | None) -> dict:
        """The entries of ``env_kwargs`` that shape the plant (:data:`PLANT_KWARGS`)."""
        return {k: v for k, v in (env_kwargs or {}).items() if k in PLANT_KWARGS}

    @property
    def wind(self) -> np.ndarray:
        """The mean wind held, NED, m/s (a copy)."""
        return self._wind.copy()

    @wind.setter
    def wind(self, wind_ned) -> None:
        w = _vector3(wind_ned, "wind_ned")
        self._wind = w
        for off in (K.E_MEAN, K.E_WIND, K.E_WSTEP):
            self._row[off:off + 3] = w

    @property
    def station(self) -> np.ndarray:
        """The station, NED, m (a copy)."""
        return self._station.copy()

    @station.setter
    def station(self, station) -> None:
        self._station = _vector3(station, "station")
        self._row[K.E_STATION:K.E_STATION + 3] = self._station

    @property
    def slots(self) -> tuple[tuple[str, int], ...]:
        """``(name, size)`` of each part of the plant state, in order."""
        return tuple((name, n) for _, n, name in self._slots)

    @property
    def n_state(self) -> int:
        """Length of the plant state."""
        return sum(n for _, n, _ in self._slots)

    @property
    def is_airship_only(self) -> bool:
        """True when the plant state is the airship's 12 alone."""
        return len(self._slots) == 1

    def state_groups(self) -> list[str]:
        """The slot name of each entry of the plant state."""
        return [name for _, n, name in self._slots for _ in range(n)]

    # ------------------------------------------------------------------ the plant
    def _load(self, x, a_prev=None) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        if x.shape != (self.n_state,):
            raise ValueError(f"x must have shape ({self.n_state},) (slots {self.slots}), "
                             f"got {x.shape}")
        E = self._row
        i = 0
        for off, n, _ in self._slots:
            E[off:off + n] = x[i:i + n]
            i += n
        if a_prev is not None:
            E[K.E_PREV:K.E_PREV + 7] = _action(a_prev, "a_prev")
        for off in (K.E_WIND, K.E_WSTEP):
            E[off:off + 3] = self._wind
        E[K.E_TIME] = 0.0
        return E

    def _unload(self) -> np.ndarray:
        E = self._row
        return np.concatenate([E[off:off + n] for off, n, _ in self._slots])

    def step(self, x, a) -> np.ndarray:
        """The plant state one control step after ``x`` under normalized action ``a``."""
        E = self._load(x)
        a = _action(a, "a")
        obs = np.empty(self.obs_dim)
        code = K.step_core(a, E, self._C, self._P, self._R, self._work, obs)
        if code == K.BAD_ACTION:
            raise ValueError(f"a contains NaN or inf: {a!r}")
        return self._unload()

    def observe(self, x, a_prev) -> np.ndarray:
        """The env's observation (float64) of plant state ``x`` after normalized ``a_prev``."""
        E = self._load(x, a_prev)
        out = np.empty(self.obs_dim)
        K.measure_into(E, self._C, self._R, self._work, out)
        return out

    def trim_state(self, x_airship, u) -> np.ndarray:
        """The plant state at an airship trim ``x_airship`` under physical command ``u``: the
        actuators on the command, the delayed command too, the integrator and the observer's
        estimate empty."""
        x_airship = np.asarray(x_airship, dtype=np.float64)
        if x_airship.shape != (12,):
            raise ValueError(f"x_airship must have shape (12,), got {x_airship.shape}")
        a0 = physical_to_action(u, self.action_low, self.action_high)
        parts = [x_airship]
        for _, n, name in self._slots[1:]:
            parts.append(a0.copy() if name in ("actuator", "delayed command") else np.zeros(n))
        return np.concatenate(parts)

    def integrator_saturated(self, x) -> list[str]:
        """Integrator axes on their clamp (anti-windup active) at plant state ``x``."""
        x = np.asarray(x, dtype=np.float64)
        i = 0
        for _, n, name in self._slots:
            if name == "integrator":
                v = x[i:i + n]
                return [f"integrator {'NED'[k]}" for k in range(n)
                        if abs(v[k]) >= INTEGRATOR_CLAMP * (1.0 - 1e-9)]
            i += n
        return []


def _vector3(v, name: str) -> np.ndarray:
    out = np.ascontiguousarray(v, dtype=np.float64)
    if out.shape != (3,) or not np.all(np.isfinite(out)):
        raise ValueError(f"{name} must be 3 finite numbers, got {v!r}")
    return out


def _action(a, name: str) -> np.ndarray:
    out = np.ascontiguousarray(a, dtype=np.float64)
    if out.shape != (7,):
        raise ValueError(f"{name} must have shape (7,), got {out.shape}")
    return out
