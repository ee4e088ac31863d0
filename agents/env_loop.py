"""The closed loop of a configured environment: the airship with its actuators, delayed
command and integrator, stepped by the environment's own compiled step.

:class:`EnvLoop` extends :class:`agents.closed_loop.ClosedLoop` with the plant-side states
the environment keeps beside the airship's 12 (``airship_gym.envs.kernels``): the actuator
positions (7, with ``actuators``), the delayed command (7, with ``command_delay``) and the
integrated position error (3, with ``integrator``, the ``v1`` observation) and the
disturbance observer's estimate (6, with ``observe_disturbance``; its model is the AS800 as
shipped, the airship the policies train on, whatever airship the loop flies). Its ``phi`` and
``obs`` are :func:`airship_gym.envs.kernels.step_core` and
:func:`~airship_gym.envs.kernels.measure_into` on a scratch row with the sensor noise, the
turbulence and the gusts off and the mean wind held: the very code the environments run, so
the linearized loop holds every state the policy's loop has. The airship is the model's
(its thrust gains 1). An integrator on its clamp at the equilibrium (anti-windup active) is
reported like a memory state on its clamp: saturated.
"""

from __future__ import annotations

import numpy as np

from airship_gym import AirshipModel
from airship_gym.envs import kernels as K
from airship_gym.envs.actions import physical_to_action
from airship_gym.envs.station_keeping import INTEGRATOR_CLAMP, StationKeepingEnv

from .closed_loop import ClosedLoop

__all__ = ["LOOP_KWARGS", "EnvLoop", "env_loop_class", "loop_kwargs"]

#: Environment arguments that shape the deterministic loop (the rest, noise, turbulence,
#: gusts and randomization, is what the check holds still or replaces by the model).
LOOP_KWARGS = ("actuators", "command_delay", "integrator", "observe_actuators",
               "observe_disturbance")


def loop_kwargs(env_kwargs: dict | None) -> dict:
    """The entries of ``env_kwargs`` that shape the loop (:data:`LOOP_KWARGS`)."""
    return {k: v for k, v in (env_kwargs or {}).items() if k in LOOP_KWARGS}


class EnvLoop(ClosedLoop):
    """:class:`~agents.closed_loop.ClosedLoop` of a station-keeping env configuration.

    Parameters
    ----------
    policy, model, wind_ned, dt, station
        As for :class:`~agents.closed_loop.ClosedLoop`.
    env_kwargs : dict, optional
        The env's ``actuators``, ``command_delay``, ``integrator``, ``observe_actuators``
        and ``observe_disturbance`` (others are ignored).

    Notes
    -----
    The plant state is ``x = (airship 12, actuators 7?, delayed command 7?, integrator 3?,
    disturbance estimate 6?)``,
    the parts present in this order when their option is on (the actuators also when they
    are ideal but observed: their state is then the command applied in the last step).
    """

    def __init__(self, policy, model: AirshipModel, wind_ned, dt: float = 0.1,
                 station=(0.0, 0.0, 0.0), env_kwargs: dict | None = None) -> None:
        kw = loop_kwargs(env_kwargs)
        self.env = StationKeepingEnv(params=model.params, formulation=model.formulation,
                                     dt=dt, **kw)
        env = self.env
        self._slots = [(K.E_X, 12, "airship")]
        if (env.actuators is not None and not env.actuators.ideal) or env.observe_actuators:
            # observed ideal actuators are a state too: the command applied in the last step
            self._slots.append((K.E_ACT, 7, "actuator"))
        if env.command_delay:
            self._slots.append((K.E_DELAY, 7, "delayed command"))
        if env.integrator:
            self._slots.append((K.E_INT, 3, "integrator"))
        if env.observe_disturbance:
            self._slots.append((K.E_DOB, K.N_DISTURBANCE, "disturbance observer"))
        n_plant = sum(n for _, n, _ in self._slots)
        super().__init__(policy, model, wind_ned, dt=dt, station=station, n_plant=n_plant)
        if model.aero != env.model.aero:
            raise ValueError("EnvLoop flies the env's full aerodynamics; the model has "
                             f"{model.aerodynamics!r}")
        self._C = env._C
        if env.observe_disturbance:  # the observer's model: the AS800 the policy trained on
            C = env._C.copy()
            nominal = StationKeepingEnv(formulation=model.formulation, dt=dt, **kw)._C
            C[K.C_PNOM:K.C_PNOM + K.P_SIZE] = nominal[K.C_PNOM:K.C_PNOM + K.P_SIZE]
            C.setflags(write=False)
            self._C = C
        self._P = np.ascontiguousarray(model.P)
        self._R = np.zeros(1, dtype=np.uint64)
        self._work = np.zeros(K.WORK_SHAPE)
        self._row = np.zeros(K.E_SIZE)
        row = self._row
        row[K.E_STATION:K.E_STATION + 3] = self.station
        for off in (K.E_MEAN, K.E_WIND, K.E_WSTEP):
            row[off:off + 3] = self.wind
        row[K.E_GAIN:K.E_GAIN + 2] = 1.0
        self.obs_dim = env.obs_dim
        self.obs_names = list(env.obs_names)

    # ------------------------------------------------------------------ layout
    def state_groups(self) -> list[str]:
        groups = super().state_groups()
        i = 12
        for _, n, name in self._slots[1:]:
            groups[i:i + n] = [name] * n
            i += n
        return groups

    def _load(self, x, a_prev=None) -> np.ndarray:
        E = self._row
        x = np.asarray(x, dtype=np.float64)
        i = 0
        for off, n, _ in self._slots:
            E[off:off + n] = x[i:i + n]
            i += n
        if a_prev is not None:
            E[K.E_PREV:K.E_PREV + 7] = a_prev
        for off in (K.E_WIND, K.E_WSTEP):
            E[off:off + 3] = self.wind
        E[K.E_TIME] = 0.0
        return E

    def _unload(self) -> np.ndarray:
        E = self._row
        return np.concatenate([E[off:off + n] for off, n, _ in self._slots])

    # ------------------------------------------------------------------ plant side
    def phi(self, x, a) -> np.ndarray:
        """One step of the env's compiled step (noise, turbulence and gusts off)."""
        E = self._load(x)
        a = np.ascontiguousarray(a, dtype=np.float64)
        obs = np.empty(self.obs_dim)
        code = K.step_core(a, E, self._C, self._P, self._R, self._work, obs)
        if code == K.BAD_ACTION:
            raise ValueError(f"action contains NaN or inf: {a!r}")
        return self._unload()

    def obs(self, x, a_prev) -> np.ndarray:
        """The env's observation (float64, its size) of plant state ``x`` after ``a_prev``."""
        E = self._load(x, np.asarray(a_prev, dtype=np.float64))
        out = np.empty(self.obs_dim)
        K.measure_into(E, self._C, self._R, self._work, out)
        return out

    def plant_state(self, x_airship, u) -> np.ndarray:
        """At a trim: the actuators on the trim command, the delayed command too, the
        integrator empty."""
        a0 = physical_to_action(u, self.low, self.high)
        parts = [np.asarray(x_airship, dtype=np.float64)]
        for _, n, _ in self._slots[1:]:
            parts.append(a0.copy() if n == 7 else np.zeros(n))
        return np.concatenate(parts)

    def plant_saturated(self, x) -> list[str]:
        """Integrator axes on their clamp (anti-windup active) at plant state ``x``."""
        i = 0
        for _, n, name in self._slots:
            if name == "integrator":
                v = np.asarray(x[i:i + n])
                return [f"integrator {'NED'[k]}" for k in range(n)
                        if abs(v[k]) >= INTEGRATOR_CLAMP * (1.0 - 1e-9)]
            i += n
        return []


def env_loop_class(env_kwargs: dict | None):
    """A ``loop_class`` for :func:`agents.closed_loop.check_policy` flying ``env_kwargs``'s
    actuators, command delay and integrator (:class:`ClosedLoop` itself when none is on)."""
    kw = loop_kwargs(env_kwargs)
    probe = StationKeepingEnv(**kw)
    if (probe.actuators is None or probe.actuators.ideal) and not probe.command_delay \
            and not probe.integrator and not probe.observe_actuators \
            and not probe.observe_disturbance:
        return ClosedLoop

    def make(policy, model, wind_ned, dt=0.1, station=(0.0, 0.0, 0.0)):
        return EnvLoop(policy, model, wind_ned, dt=dt, station=station, env_kwargs=kw)

    return make
