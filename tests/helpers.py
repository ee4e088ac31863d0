"""Small numerical helpers and the mirror reflection shared by the test files (no dynamics
here)."""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp


def integrate_reference(model, x0, actions, wind, dt, rtol=1e-10, atol=1e-10):
    """DOP853 solution under zero-order-hold actions; states at each step boundary."""
    states = [np.asarray(x0, dtype=float)]
    x = states[0]
    wind = np.asarray(wind, dtype=float)
    for u in actions:
        sol = solve_ivp(lambda t, y, u=u: model.derivatives(y, u, wind), (0.0, dt), x,
                        method="DOP853", rtol=rtol, atol=atol)
        x = sol.y[:, -1]
        states.append(x)
    return np.array(states)


#: The reflection y -> -y about the airship's x-z plane, on the state
#: ``[N, E, D, phi, theta, psi, u, v, w, p, q, r]`` and on a NED wind.
MIRROR_STATE = np.array([1, -1, 1, -1, 1, -1, 1, -1, 1, -1, 1, -1.0])
MIRROR_WIND = np.array([1, -1, 1.0])


def mirror_action(u):
    """The reflection on an action (physical or normalized): the engines swap; rudder,
    aileron and tail motor change sign."""
    return np.array([u[1], u[0], u[2], u[3], -u[4], -u[5], -u[6]])


def closest(values, target):
    """Distance from ``target`` to the nearest entry of ``values``."""
    return np.min(np.abs(np.asarray(values) - target))


def assert_row_flies_as_the_single_env(single, vec, seed, n_steps):
    """Sub-env 1 of ``vec`` (seeded ``seed``, so ``seed + 1`` for row 1) and ``single``
    (seeded ``seed + 1``) under the same random actions: the same observations, rewards and
    step winds to the bit, until the single env's episode ends."""
    o1, _ = single.reset(seed=seed + 1)
    O, _ = vec.reset(seed=seed)
    np.testing.assert_array_equal(o1, O[1])
    rng = np.random.default_rng(0)
    for _ in range(n_steps):
        a = rng.uniform(-1, 1, 7).astype(np.float32)
        o1, r1, t1, _, info1 = single.step(a)
        O, R, _, _, info = vec.step(np.tile(a, (vec.num_envs, 1)))
        np.testing.assert_array_equal(o1, O[1])
        assert r1 == R[1]
        np.testing.assert_array_equal(info1["wind_ned"], info["wind_ned"][1])
        if t1:
            break
