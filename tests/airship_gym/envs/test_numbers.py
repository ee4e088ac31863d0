"""Tests that pin the numbers: reward terms, evaluation metrics and the starting-state
distribution against values derived by hand from their formulas (never by calling the compiled
function under test for the expected value).

The formulas (docs/environment.md, :mod:`airship_gym.envs.rewards`,
:mod:`agents.evaluation.episodes`,
:func:`airship_gym.envs.sampling.sample_episode`):

- position ``w_p / (1 + d / R)``, attitude ``-w_a (phi^2 + theta^2)``, rates
  ``-w_r (p^2 + q^2 + r^2)``, energy ``-w_e (f_s^2 + f_p^2 + f_t^2) / 3`` with
  ``f_s = (a_0 + 1) / 2``, ``f_p = (a_1 + 1) / 2``, ``f_t = |a_6|``, action rate
  ``-w_ar sum_i (a_i - a_prev,i)^2 / 28``, termination ``-w_t``;
- TWR5: steps with the 3-D distance ``d <= 5 m`` over the full episode length;
- the start: horizontal offset uniform over a disc of radius ``R_h`` (``rho = R_h sqrt(z)``),
  vertical offset ``U(-R_v, R_v)``, heading ``U(-pi, pi)``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import airship_gym  # noqa: F401  (registers the ids)
from airship_gym.envs import StationKeepingEnv
from airship_gym.envs.rewards import REWARD_TERMS, RewardWeights, reward_terms
from airship_gym.envs.sampling import EpisodeConfig, sample_episode

CALM = {"wind_max": 0.0, "wind_vertical_max": 0.0}


def state(N=0.0, E=0.0, D=0.0, phi=0.0, theta=0.0, psi=0.0, u=0.0, v=0.0, w=0.0, p=0.0,
          q=0.0, r=0.0) -> np.ndarray:
    return np.array([N, E, D, phi, theta, psi, u, v, w, p, q, r], dtype=float)


# ---------------------------------------------------------------------------- reward terms
# d = |(3, 4, 12)| = 13 m; phi^2 + theta^2 = 0.01 + 0.04; p^2 + q^2 + r^2 = 0.01 + 0.04 + 0.04
# u^2 + v^2 + w^2 = 1 + 4 + 4 = 9 (m/s)^2
X = state(N=3.0, E=-4.0, D=12.0, phi=0.1, theta=-0.2, psi=2.0, u=1.0, v=-2.0, w=2.0, p=0.1,
          q=0.2, r=-0.2)
# f_s = 0.5, f_p = 1, f_t = 0.5: (0.25 + 1 + 0.25) / 3 = 0.5
A = np.array([0.0, 1.0, 0.5, -0.5, 0.0, 0.0, -0.5])
# a - a_prev = (1, 2, 0, -1, 0, 0, -1): sum of squares 7
A_PREV = np.array([-1.0, -1.0, 0.5, 0.5, 0.0, 0.0, 0.5])


def test_each_reward_term_at_default_weights_by_hand():
    t = reward_terms(X, A, A_PREV, radius=5.0)
    assert t["position"] == pytest.approx(1.0 / (1.0 + 13.0 / 5.0), abs=1e-15)  # 0.27778
    assert t["attitude"] == pytest.approx(-0.5 * 0.05, abs=1e-15)  # -0.025
    assert t["rates"] == pytest.approx(-1.0 * 0.09, abs=1e-15)  # -0.09
    assert t["energy"] == pytest.approx(-0.05 * 0.5, abs=1e-15)  # -0.025
    assert t["action_rate"] == pytest.approx(-0.05 * 7.0 / 28.0, abs=1e-15)  # -0.0125
    assert t["termination"] == 0.0
    assert t["velocity"] == 0.0  # off by default
    assert reward_terms(X, A, A_PREV, terminated=True)["termination"] == -20.0
    assert sum(t.values()) == pytest.approx(1.0 / 3.6 - 0.025 - 0.09 - 0.025 - 0.0125, abs=1e-15)


def test_each_weight_scales_its_own_term_and_the_radius_the_position():
    w = {"position": 2.0, "attitude": 3.0, "rates": 5.0, "energy": 7.0, "action_rate": 11.0,
         "termination": 13.0, "velocity": 17.0}
    t = reward_terms(X, A, A_PREV, terminated=True, weights=w, radius=4.0)
    assert t == pytest.approx({"position": 2.0 / (1.0 + 13.0 / 4.0), "attitude": -3.0 * 0.05,
                               "rates": -5.0 * 0.09, "energy": -7.0 * 0.5,
                               "action_rate": -11.0 * 7.0 / 28.0, "termination": -13.0,
                               "velocity": -17.0 * 9.0 / (1.0 + 13.0 / 4.0)},
                              abs=1e-14)


def test_the_velocity_term_charges_ground_speed_with_the_position_terms_shape():
    """Full weight per (m/s)^2 at the station, half on the radius, a fifth at 4 R; only the
    translational velocity counts, in any direction (its norm is the ground speed)."""
    w = {"velocity": 0.25}
    at = {0.0: 1.0, 5.0: 0.5, 20.0: 0.2}
    for d, shape in at.items():
        for V in ((2.0, 0.0, 0.0), (0.0, -2.0, 0.0), (1.2, 1.6, 0.0), (0.0, 0.0, 2.0)):
            x = state(N=d, u=V[0], v=V[1], w=V[2], p=0.3, q=-0.3, r=0.3)
            got = reward_terms(x, A, A_PREV, weights=w)["velocity"]
            assert got == pytest.approx(-0.25 * 4.0 * shape, abs=1e-15)
    assert reward_terms(state(p=1.0, q=1.0, r=1.0), A, A_PREV, weights=w)["velocity"] == 0.0


def test_the_station_is_subtracted_in_every_axis_and_actions_are_clipped():
    # the same offsets from a station at (10, 20, -30): d = 13 m again
    t = reward_terms(X + state(N=10.0, E=20.0, D=-30.0), A, A_PREV, station=(10, 20, -30))
    assert t["position"] == pytest.approx(1.0 / 3.6, abs=1e-15)
    # a_0 = 3 acts as 1 (f_s = 1), a_6 = -4 as -1 (f_t = 1): (1 + 0 + 1) / 3; change from
    # the clipped previous action (-1 for -7): (2^2 + 0 + ... + 2^2) / 28 = 8 / 28
    a, prev = np.array([3.0, -1.0, 0, 0, 0, 0, -4.0]), np.array([-7.0, -1.0, 0, 0, 0, 0, 1.0])
    t = reward_terms(state(), a, prev)
    assert t["energy"] == pytest.approx(-0.05 * 2.0 / 3.0, abs=1e-15)
    assert t["action_rate"] == pytest.approx(-0.05 * 8.0 / 28.0, abs=1e-15)


def _by_hand(x, a, a_prev, radius=5.0, terminated=False, w_velocity=0.0) -> dict[str, float]:
    """The terms at the default weights (``velocity``'s given), from the formulas in plain
    Python."""
    d = math.sqrt(x[0] ** 2 + x[1] ** 2 + x[2] ** 2)
    a = [min(1.0, max(-1.0, float(v))) for v in a]
    fs, fp, ft = (a[0] + 1) / 2, (a[1] + 1) / 2, abs(a[6])
    return {"position": 1.0 / (1.0 + d / radius), "attitude": -0.5 * (x[3] ** 2 + x[4] ** 2),
            "rates": -1.0 * (x[9] ** 2 + x[10] ** 2 + x[11] ** 2),
            "energy": -0.05 * (fs * fs + fp * fp + ft * ft) / 3.0,
            "action_rate": -0.05 * sum((ai - bi) ** 2 for ai, bi in zip(a, a_prev)) / 28.0,
            "termination": -20.0 if terminated else 0.0,
            "velocity": -w_velocity * (x[6] ** 2 + x[7] ** 2 + x[8] ** 2) / (1.0 + d / radius)}


def test_the_env_and_the_vector_env_pay_the_formula_on_their_own_state():
    """The env's step: terms on the state after the step, the previous action zero after reset
    and the last clipped action after that."""
    from airship_gym.envs.vector import StationKeepingVectorEnv

    x0 = state(N=3.0, E=-2.0, D=1.5, phi=0.05, theta=-0.1, psi=0.3, u=0.5, p=0.05, r=-0.1)
    env = StationKeepingEnv(**CALM)
    env.reset(seed=0, options={"initial_state": x0})
    venv = StationKeepingVectorEnv(num_envs=2, **CALM)
    venv.reset(seed=0, options={"initial_state": np.stack([x0, x0])})
    a1 = np.array([0.5, -0.5, 1.0, -1.0, 0.25, 0.0, 0.5])
    a2 = np.array([2.0, -0.5, 0.0, -1.0, 0.25, 0.0, -0.5])  # a_0 clipped to 1
    prev = np.zeros(7)
    for a in (a1, a2):
        _, r, term, trunc, info = env.step(a)
        _, vr, _, _, vinfo = venv.step(np.stack([a, a]))
        expect = _by_hand(env.state, a, prev)
        got = {t: info[f"reward_{t}"] for t in REWARD_TERMS}
        assert got == pytest.approx(expect, abs=1e-12)
        assert r == pytest.approx(sum(expect.values()), abs=1e-12)
        assert vr[1] == pytest.approx(r, abs=1e-12)
        assert {t: vinfo[f"reward_{t}"][1] for t in REWARD_TERMS} == pytest.approx(expect,
                                                                                  abs=1e-12)
        prev = np.clip(a, -1.0, 1.0)
    # the first step's change from zero: 0.25 + 0.25 + 1 + 1 + 0.0625 + 0 + 0.25 = 2.8125
    # and its energy: f = 0.75, 0.25, 0.5: (0.5625 + 0.0625 + 0.25) / 3
    env.reset(seed=0, options={"initial_state": x0})
    info = env.step(a1)[4]
    assert info["reward_action_rate"] == pytest.approx(-0.05 * 2.8125 / 28.0, abs=1e-15)
    assert info["reward_energy"] == pytest.approx(-0.05 * 0.875 / 3.0, abs=1e-15)


def test_the_velocity_term_is_paid_on_the_state_after_the_step_in_both_envs():
    """With ``reward_weights={"velocity": w}`` the env and the vector env pay
    ``-w |V|^2 / (1 + d / R)`` on their own state, and the other terms are unchanged."""
    from airship_gym.envs.vector import StationKeepingVectorEnv

    x0 = state(N=2.0, E=-1.0, D=0.5, u=1.5, v=-0.5, w=0.25)
    kw = dict(CALM, reward_weights={"velocity": 0.3})
    env = StationKeepingEnv(**kw)
    env.reset(seed=0, options={"initial_state": x0})
    venv = StationKeepingVectorEnv(num_envs=2, **kw)
    venv.reset(seed=0, options={"initial_state": np.stack([x0, x0])})
    a = np.array([0.5, -0.5, 1.0, -1.0, 0.25, 0.0, 0.5])
    _, r, _, _, info = env.step(a)
    _, vr, _, _, vinfo = venv.step(np.stack([a, a]))
    expect = _by_hand(env.state, a, np.zeros(7), w_velocity=0.3)
    assert expect["velocity"] < -0.1  # about 1.6 m/s, 2 m out
    assert {t: info[f"reward_{t}"] for t in REWARD_TERMS} == pytest.approx(expect, abs=1e-12)
    assert {t: vinfo[f"reward_{t}"][0] for t in REWARD_TERMS} == pytest.approx(expect,
                                                                              abs=1e-12)
    assert r == pytest.approx(sum(expect.values()), abs=1e-12) and vr[0] == pytest.approx(r)


def test_the_termination_penalty_is_paid_on_the_terminating_step_only():
    env = StationKeepingEnv(**CALM)  # max_distance 100 m
    env.reset(seed=0, options={"initial_state": state(N=99.9, u=5.0)})  # 0.5 m out in 0.1 s
    _, r, term, trunc, info = env.step(np.full(7, -1.0))
    assert term and not trunc and info["reward_termination"] == -20.0
    expect = _by_hand(env.state, np.full(7, -1.0), np.zeros(7), terminated=True)
    assert r == pytest.approx(sum(expect.values()), abs=1e-12)
    import gymnasium as gym

    env = gym.make("airship_gym/StationKeeping-v0", max_episode_steps=2, **CALM)
    env.reset(seed=0, options={"initial_state": state()})
    env.step(np.full(7, -1.0))
    _, _, term, trunc, info = env.step(np.full(7, -1.0))
    assert trunc and not term and info["reward_termination"] == 0.0


# ---------------------------------------------------------------------------- metrics
class _ScriptedVectorEnv:
    """A stand-in for the vector env in :func:`agents.evaluation.episodes.run_episodes`: the CV
    follows a given path (positions per step), each episode ending where the script says."""

    path: np.ndarray = np.zeros((0, 0, 3))  # (N, T, 3)
    ends: dict[int, int] = {}  # episode -> step index on which it terminates

    def __init__(self, num_envs, max_episode_steps, **kwargs):
        from airship_gym.envs.actions import default_action_bounds

        class _Template:
            station = np.zeros(3)

        low, high = default_action_bounds()
        self.template = _Template()
        self.template.model = type("M", (), {"action_low": low, "action_high": high})()
        self.dt = 0.1
        self.n = num_envs
        self.k = -1

    def reset(self, seed=None, options=None):
        return np.zeros((self.n, 21)), {}

    @property
    def states(self):
        x = np.zeros((self.n, 12))
        x[:, :3] = self.path[:, max(self.k, 0)]
        return x

    def step(self, a):
        self.k += 1
        term = np.array([self.ends.get(i) == self.k for i in range(self.n)])
        trunc = np.full(self.n, self.k == self.path.shape[1] - 1)
        return np.zeros((self.n, 21)), np.ones(self.n), term, trunc, {}

    def close(self):
        pass


class _Constant:
    def __init__(self, actions):
        self.actions = actions
        self.k = 0

    def act(self, obs):
        a = self.actions[self.k % len(self.actions)]
        self.k += 1
        return np.tile(a, (obs.shape[0], 1))


def _run(monkeypatch, path, ends=None, actions=(np.zeros(7),)):
    import airship_gym.envs.vector
    from agents.evaluation.episodes import run_episodes
    from agents.evaluation.suites import EpisodeSpec

    monkeypatch.setattr(_ScriptedVectorEnv, "path", np.asarray(path, dtype=float))
    monkeypatch.setattr(_ScriptedVectorEnv, "ends", dict(ends or {}))
    monkeypatch.setattr(airship_gym.envs.vector, "StationKeepingVectorEnv", _ScriptedVectorEnv)
    specs = [EpisodeSpec(index=i, seed=i, wind_ned=(0.0, 0.0, 0.0), wind_speed=0.0, wind_bin=0)
             for i in range(len(path))]
    return run_episodes(_Constant(list(actions)), specs, max_episode_steps=len(path[0]))


def test_twr_and_rms_metrics_by_hand(monkeypatch):
    """400 steps (40 s): 100 at horizontal 3 m and vertical 4.5 m (d = 5.41 m, outside 5 m
    although the horizontal error is inside), 250 at (0, 4, 2.9) (d = 4.94 m), 50 at
    (1, 1, 1) (d = 1.73 m); t > 30 s is steps 300-399."""
    path = [[(3.0, 0.0, 4.5)] * 100 + [(0.0, 4.0, 2.9)] * 250 + [(1.0, 1.0, -1.0)] * 50]
    e = _run(monkeypatch, path)["episodes"][0]
    assert e["steps"] == 400 and not e["terminated"]
    assert e["twr5"] == 300 / 400 and e["twr2"] == 50 / 400
    assert e["twr5_after30"] == 100 / 100 and e["twr2_after30"] == 50 / 100
    # sqrt((100 * 9 + 250 * 16 + 50 * 2) / 400) = sqrt(12.5)
    assert e["rms_horizontal"] == pytest.approx(math.sqrt(12.5), rel=1e-12)
    # sqrt((100 * 20.25 + 250 * 8.41 + 50 * 1) / 400) = sqrt(10.44375)
    assert e["rms_vertical"] == pytest.approx(math.sqrt(10.44375), rel=1e-12)
    # after 30 s: 50 at 4 m and 50 at sqrt(2) m: sqrt((800 + 100) / 100) = 3
    assert e["rms_horizontal_after30"] == pytest.approx(3.0, rel=1e-12)
    # sorted horizontal: 50 x 1.41, 100 x 3, 250 x 4; vertical: 50 x 1, 250 x 2.9, 100 x 4.5
    assert e["p95_horizontal"] == pytest.approx(4.0) and e["p95_vertical"] == pytest.approx(4.5)
    assert e["return"] == 400.0


def test_twr_after_30_s_of_an_episode_one_step_past_30_s_is_that_step(monkeypatch):
    """301 steps (30.1 s) at the station: one step after 30 s, inside both radii: 1 / 1."""
    e = _run(monkeypatch, [[(0.0, 0.0, 0.0)] * 301])["episodes"][0]
    assert e["steps"] == 301
    assert e["twr5_after30"] == 1.0 and e["twr2_after30"] == 1.0


def test_twr_counts_the_time_after_a_termination_as_outside(monkeypatch):
    """At the station throughout, terminated on step 199 (20 s of 40 s)."""
    e = _run(monkeypatch, [[(0.0, 0.0, 0.0)] * 400], ends={0: 199})["episodes"][0]
    assert e["terminated"] and e["steps"] == 200
    assert e["twr5"] == 0.5 and e["twr2"] == 0.5 and e["twr5_after30"] == 0.0
    assert e["rms_horizontal"] == 0.0 and e["return"] == 200.0


def test_thrust_impulse_saturation_and_action_rate_by_hand(monkeypatch):
    """Alternating a = (0, 1, 0, 0, 0, 0, -0.5) and (0, 1, 0, 0, 0, 0, 0.5) for 10 steps:
    thrust per step 25 (1/2)^2 + 25 + |-2.5| = 33.75 N, 3.375 N s per 0.1 s step; every step
    has the port engine at its bound; the change is 1 in one of seven entries on each of the
    9 later steps: RMS sqrt(1 / 7)."""
    a1 = np.array([0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -0.5])
    a2 = np.array([0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.5])
    e = _run(monkeypatch, [[(0.0, 0.0, 0.0)] * 10], actions=(a1, a2))["episodes"][0]
    assert e["thrust_Ns"] == pytest.approx(10 * 33.75 * 0.1, rel=1e-12)
    assert e["saturated"] == 1.0
    assert e["saturated_by_actuator"] == {"thrust_starboard": 0.0, "thrust_port": 1.0,
                                          "vectoring": 0.0, "elevator": 0.0, "rudder": 0.0,
                                          "aileron": 0.0, "tail_thrust": 0.0}
    assert e["action_rate"] == pytest.approx(math.sqrt(1.0 / 7.0), rel=1e-12)


def test_twr_thresholds_are_inclusive_and_exact(monkeypatch):
    """10 steps each at d = 2 m (inside 2 m), 2.2 m (outside 2, inside 5), 5 m (inside 5 m,
    3-4-5) and sqrt(9 + 4.01^2) = 5.008 m (outside)."""
    path = [[(2.0, 0.0, 0.0)] * 10 + [(0.0, 0.0, -2.2)] * 10 + [(3.0, 0.0, 4.0)] * 10
            + [(0.0, 3.0, 4.01)] * 10]
    e = _run(monkeypatch, path)["episodes"][0]
    assert e["twr2"] == 10 / 40 and e["twr5"] == 30 / 40


def test_percentiles_and_rms_of_a_ramp(monkeypatch):
    """The CV at (0.1 k, 0, 0.05 k) on step k = 0..99: horizontal errors 0, 0.1, .., 9.9 m.
    numpy's linear percentile of 100 sorted values sits at 0.95 x 99 = 94.05: 9.405 m
    horizontally and 4.7025 m vertically; RMS ``0.1 sqrt(sum k^2 / 100) = 0.1 sqrt(3283.5)``
    (``sum_0^99 k^2 = 99 100 199 / 6``); d = 0.1118 k, within 5 m for k <= 44, within 2 m
    for k <= 17."""
    path = [[(0.1 * k, 0.0, 0.05 * k) for k in range(100)]]
    e = _run(monkeypatch, path)["episodes"][0]
    assert e["p95_horizontal"] == pytest.approx(9.405, rel=1e-12)
    assert e["p95_vertical"] == pytest.approx(4.7025, rel=1e-12)
    assert e["rms_horizontal"] == pytest.approx(0.1 * math.sqrt(3283.5), rel=1e-12)
    assert e["rms_vertical"] == pytest.approx(0.05 * math.sqrt(3283.5), rel=1e-12)
    assert e["twr5"] == 45 / 100 and e["twr2"] == 18 / 100


def test_summary_is_the_mean_over_episodes(monkeypatch):
    from agents.evaluation.episodes import summarize

    path = [[(3.0, 0.0, 4.5)] * 10, [(3.0, 0.0, 3.5)] * 10, [(0.0, 0.0, 0.0)] * 10]
    res = _run(monkeypatch, path, ends={2: 4})
    s = summarize(res["episodes"])
    # TWR5 0, 1 (d = 4.61 m) and 5 / 10; termination 1 of 3
    assert s["twr5"] == pytest.approx(0.5) and s["termination_rate"] == pytest.approx(1 / 3)
    assert s["rms_vertical"] == pytest.approx((4.5 + 3.5 + 0.0) / 3)
    assert s["mean_return"] == pytest.approx((10 + 10 + 5) / 3) and s["episodes"] == 3


# ---------------------------------------------------------------------------- starting state
N_DRAWS = 20_000


def _draws(config: EpisodeConfig, n: int = N_DRAWS):
    rng = np.random.default_rng(12345)
    eps = [sample_episode(rng, config) for _ in range(n)]
    return np.array([e.initial_state for e in eps]), np.array([e.wind_ned for e in eps])


def _within(mean, expect, sd, n=N_DRAWS):
    """|mean - expect| within 4.5 standard errors ``sd / sqrt(n)``."""
    se = sd / math.sqrt(n)
    assert abs(mean - expect) < 4.5 * se, (mean, expect, se)


def test_the_start_offset_is_uniform_over_a_disc_and_an_interval():
    """``rho = R sqrt(z)``: ``E[rho^2] = R^2 / 2`` (sd of ``rho^2``: ``R^2 / sqrt(12)``),
    ``E[rho] = 2 R / 3`` (sd ``R / sqrt(18)``), ``P(rho < R / 2) = 1 / 4``; ``R z`` would give
    ``R^2 / 3``, ``R / 2`` and 1 / 2. The vertical offset ``U(-V, V)``: ``E[dz] = 0`` (sd
    ``V / sqrt(3)``), ``E[dz^2] = V^2 / 3`` (sd ``V^2 sqrt(4 / 45)``). The bearing is uniform:
    ``E[cos] = E[sin] = 0`` (sd ``1 / sqrt(2)``)."""
    R, V = 8.0, 2.0
    x, _ = _draws(EpisodeConfig(offset_horizontal=R, offset_vertical=V, **CALM))
    rho2 = x[:, 0] ** 2 + x[:, 1] ** 2
    assert rho2.max() <= R * R and np.abs(x[:, 2]).max() <= V
    _within(rho2.mean(), R * R / 2, R * R / math.sqrt(12))
    _within(np.sqrt(rho2).mean(), 2 * R / 3, R / math.sqrt(18))
    _within(np.mean(rho2 < (R / 2) ** 2), 0.25, math.sqrt(0.25 * 0.75))
    _within(x[:, 2].mean(), 0.0, V / math.sqrt(3))
    _within(np.mean(x[:, 2] ** 2), V * V / 3, V * V * math.sqrt(4 / 45))
    bearing = np.arctan2(x[:, 1], x[:, 0])
    _within(np.cos(bearing).mean(), 0.0, math.sqrt(0.5))
    _within(np.sin(bearing).mean(), 0.0, math.sqrt(0.5))
    # heading U(-pi, pi): E[psi] = 0 (sd pi / sqrt(3)), E[psi^2] = pi^2 / 3
    _within(x[:, 5].mean(), 0.0, math.pi / math.sqrt(3))
    _within(np.mean(x[:, 5] ** 2), math.pi ** 2 / 3, math.pi ** 2 * math.sqrt(4 / 45))
    # level, at rest without drift
    assert not x[:, [3, 4, 9, 10, 11]].any()



@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_each_episode_is_its_first_eight_uniforms_by_hand(seed):
    """The wind and the start of an episode from the generator's first uniforms ``z``:
    speed ``W z0``, direction ``pi (2 z1 - 1)``, vertical ``V_w (2 z2 - 1)``; the start at
    ``R sqrt(z3)`` from the station on the bearing ``pi (2 z4 - 1)`` (north ``cos``, east
    ``sin``), ``V (2 z5 - 1)`` down, heading ``pi (2 z6 - 1)``; no drift when
    ``z7 >= drift_probability``. A station off the origin carries the start with it."""
    W, Vw, R, V = 4.0, 0.5, 8.0, 2.0
    station = np.array([30.0, -20.0, -5.0])
    config = EpisodeConfig(wind_max=W, wind_vertical_max=Vw, offset_horizontal=R,
                           offset_vertical=V, drift_probability=0.0)
    z = np.random.default_rng(seed).random(config.n_uniforms)
    ep = sample_episode(np.random.default_rng(seed), config, station=tuple(station))
    d, b = math.pi * (2 * z[1] - 1), math.pi * (2 * z[4] - 1)
    np.testing.assert_allclose(ep.wind_ned, [W * z[0] * math.cos(d), W * z[0] * math.sin(d),
                                             Vw * (2 * z[2] - 1)], rtol=0, atol=1e-14)
    rho = R * math.sqrt(z[3])
    want = np.zeros(12)
    want[:3] = station + [rho * math.cos(b), rho * math.sin(b), V * (2 * z[5] - 1)]
    want[5] = math.pi * (2 * z[6] - 1)
    np.testing.assert_allclose(ep.initial_state, want, rtol=0, atol=1e-12)

def test_the_env_draws_its_start_from_its_own_offsets():
    """The vector env's 4,000 resets (the env's sampler, each row its own generator)."""
    from airship_gym.envs.vector import StationKeepingVectorEnv

    n, R, V = 4000, 6.0, 1.0
    venv = StationKeepingVectorEnv(num_envs=n, offset_horizontal=R, offset_vertical=V,
                                   drift_probability=0.0, **CALM)
    venv.reset(seed=7)
    x = venv.states
    rho2 = x[:, 0] ** 2 + x[:, 1] ** 2
    _within(rho2.mean(), R * R / 2, R * R / math.sqrt(12), n)
    _within(np.mean(x[:, 2] ** 2), V * V / 3, V * V * math.sqrt(4 / 45), n)
    assert rho2.max() <= R * R and np.abs(x[:, 2]).max() <= V


def test_the_wind_is_drawn_as_documented():
    """``speed``: ``|w_h| ~ U(0, W)``, ``E = W / 2`` (sd ``W / sqrt(12)``); ``disc``:
    ``|w_h| = W sqrt(z)``, ``E[|w_h|^2] = W^2 / 2`` (sd ``W^2 / sqrt(12)``); vertical
    ``U(-W_v, W_v)``, ``E[w_v^2] = W_v^2 / 3``. A drifting start moves with the wind (zero
    airspeed): ``|V| = |w|``, in ``drift_probability`` of the episodes (binomial sd)."""
    W, Wv = 4.0, 0.5
    x, w = _draws(EpisodeConfig(wind_max=W, wind_vertical_max=Wv, drift_probability=0.3),
                  8000)
    h = np.hypot(w[:, 0], w[:, 1])
    _within(h.mean(), W / 2, W / math.sqrt(12), 8000)
    _within(np.mean(w[:, 2] ** 2), Wv * Wv / 3, Wv * Wv * math.sqrt(4 / 45), 8000)
    speed = np.linalg.norm(x[:, 6:9], axis=1)
    drifting = speed > 0
    _within(drifting.mean(), 0.3, math.sqrt(0.3 * 0.7), 8000)
    assert np.allclose(speed[drifting], np.linalg.norm(w[drifting], axis=1), rtol=1e-12)
    _, w = _draws(EpisodeConfig(wind_max=W, wind_vertical_max=Wv, wind_distribution="disc"),
                  8000)
    h2 = w[:, 0] ** 2 + w[:, 1] ** 2
    _within(h2.mean(), W * W / 2, W * W / math.sqrt(12), 8000)


def test_the_vertical_wind_is_symmetric_about_zero():
    """``U(-W_v, W_v)``: ``E[w_v] = 0`` (sd ``W_v / sqrt(3)``), ``P(w_v < 0) = 1 / 2``
    (binomial sd ``1 / 2``) and ``E[|w_v|] = W_v / 2`` (sd ``W_v / sqrt(12)``). ``U(0, W_v)``
    has the same ``E[w_v^2] = W_v^2 / 3`` but ``E[w_v] = W_v / 2`` and no downward winds."""
    Wv = 0.5
    _, w = _draws(EpisodeConfig(wind_max=4.0, wind_vertical_max=Wv), 8000)
    assert np.abs(w[:, 2]).max() <= Wv
    _within(w[:, 2].mean(), 0.0, Wv / math.sqrt(3), 8000)
    _within(np.mean(w[:, 2] < 0.0), 0.5, 0.5, 8000)
    _within(np.abs(w[:, 2]).mean(), Wv / 2, Wv / math.sqrt(12), 8000)


def test_reward_weights_defaults_are_the_documented_ones():
    assert RewardWeights().vector(5.0).tolist() == [1.0, 0.5, 1.0, 0.05, 0.05, 20.0, 0.0, 5.0]


# ---------------------------------------------------------------------------- sensors
def test_sensor_standard_deviations_in_si_units_by_hand():
    """as800.yaml's sensors: 0.3 m, 0.5 m, 0.05 m/s, 0.2 deg, 0.3 deg/s, 0.2 m/s, in SI units
    in the order of the observation's first 14 entries."""
    from airship_gym.envs.avionics import SensorModel

    deg = math.pi / 180.0
    expect = [0.3, 0.3, 0.5, 0.05, 0.05, 0.05, 0.2 * deg, 0.2 * deg, 0.3 * deg, 0.3 * deg,
              0.3 * deg, 0.2, 0.2, 0.2]
    assert SensorModel.as_built().vector() == pytest.approx(expect, rel=1e-12)
    # in the env: the roll entry sin(phi + n) at phi = 0 has sd 0.2 deg = 3.49e-3
    # (sd of a sample sd: sigma / sqrt(2 n))
    from airship_gym.envs.vector import StationKeepingVectorEnv

    n = 4000
    venv = StationKeepingVectorEnv(num_envs=n, sensor_noise=True, **CALM)
    obs, _ = venv.reset(seed=0, options={"initial_state": np.zeros(12)})
    sd = float(np.std(obs[:, 6]))
    assert abs(sd - 0.2 * deg) < 4.5 * 0.2 * deg / math.sqrt(2 * n)


# ---------------------------------------------------------------------------- hyperparameters
@pytest.mark.parametrize("key", ["gamma", "gae_lambda"])
def test_discounts_are_in_the_half_open_unit_interval(key):
    from agents.training.hyperparams import load_hyperparams

    for bad in (0, 0.0, -0.5, 1.0000001):
        with pytest.raises(ValueError, match=rf"{key} must be a number in \(0, 1\]"):
            load_hyperparams(overrides={key: bad})
    assert load_hyperparams(overrides={key: 1})[key] == 1


def test_batch_size_must_divide_the_rollout_not_the_steps_per_env():
    """4 envs x 48 steps = 192 = 3 x 64: a batch of 64 divides the rollout (not 48); 4 x 40 =
    160 is not a multiple of 64."""
    from agents.training.hyperparams import load_hyperparams

    hp = load_hyperparams(overrides={"n_envs": 4, "n_steps": 48, "batch_size": 64})
    assert hp["batch_size"] == 64
    with pytest.raises(ValueError, match=r"batch_size must divide n_envs \* n_steps \(4 \* 40\)"):
        load_hyperparams(overrides={"n_envs": 4, "n_steps": 40, "batch_size": 64})


# ---------------------------------------------------------------------------- integrator
def test_the_integrated_error_is_observed_in_the_heading_frame():
    """Nose east (``psi = pi / 2``): the heading frame's forward axis points east and its
    right axis south, so the three integrator entries are ``(I_E, -I_N, I_D) / 10`` (the
    integrator scale, m s). Held near (3, -2, 1) m for 10 steps of 0.1 s, ``I`` is near
    ``(3, -2, 1)`` m s: entries near (-0.2, -0.3, 0.1)."""
    env = StationKeepingEnv(integrator=True, **CALM)
    env.reset(seed=0, options={"initial_state": state(N=3.0, E=-2.0, D=1.0, psi=math.pi / 2)})
    for _ in range(10):
        obs, *_ = env.step(np.array([-1.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0]))
    iN, iE, iD = env.integrated_error
    assert (iN, iE, iD) == pytest.approx((3.0, -2.0, 1.0), abs=0.1)
    psi = env.state[5]
    assert psi == pytest.approx(math.pi / 2, abs=0.01)
    c, s = math.cos(psi), math.sin(psi)
    np.testing.assert_allclose(obs[21:24], [(c * iN + s * iE) / 10, (-s * iN + c * iE) / 10,
                                            iD / 10], rtol=1e-6, atol=1e-7)
    assert obs[21:24] == pytest.approx((-0.2, -0.3, 0.1), abs=0.01)


# ---------------------------------------------------------------------------- propulsion
def test_engine_forces_and_moments_at_thirty_degrees_of_vectoring_by_hand():
    """Starboard 15 N, port 5 N, tilted 30 deg up along ``(cos mu, 0, -sin mu)``, engines at
    ``(0.4, +/-0.65, 1.3)`` m (as800.yaml), tail motor 2 N at x = -4.5 m. Force
    ``(20 cos 30, 2, -20 sin 30) = (10 sqrt(3), 2, -10)`` N; ``r x d = (-y s, z c + x s, -y c)``
    summed over the engines: roll ``-0.65 x 0.5 x 10 = -3.25``, pitch
    ``(1.3 sqrt(3) / 2 + 0.4 / 2) 20 = 13 sqrt(3) + 4``, yaw
    ``-0.65 sqrt(3) / 2 x 10 - 4.5 x 2 = -3.25 sqrt(3) - 9`` N m."""
    from airship_gym import AirshipModel, AirshipParams

    p = AirshipParams.as800()
    assert (p.engine_x, p.engine_y, p.engine_z, p.tail_x) == (0.4, 0.65, 1.3, -4.5)
    F = AirshipModel(p).terms(state(), np.array([15.0, 5.0, math.pi / 6, 0, 0, 0, 2.0]))["F_p"]
    r3 = math.sqrt(3.0)
    np.testing.assert_allclose(F, [10 * r3, 2.0, -10.0, -3.25, 13 * r3 + 4, -3.25 * r3 - 9],
                               rtol=1e-12, atol=1e-12)


# ---------------------------------------------------------------------------- closed-loop sweep
def test_the_default_sweep_includes_its_largest_wind():
    """Calm air once, then 1, 2, .., 5 m/s from each of the three directions: 1 + 5 x 3 = 16
    cases, the last a 5 m/s crosswind from the east, ``(0, -5, 0)`` NED (the air moves west);
    a step of 2.5 m/s gives 2.5 and 5; a step equal to the maximum gives that wind alone."""
    from agents.closed_loop.check import default_sweep

    cases = default_sweep(5.0, 1.0)
    assert len(cases) == 16 and cases[0].speed == 0.0 and cases[0].direction == "calm"
    assert [c.speed for c in cases[1:]] == [s for s in (1.0, 2.0, 3.0, 4.0, 5.0)
                                            for _ in range(3)]
    assert cases[-1].direction == "crosswind"
    np.testing.assert_allclose(cases[-1].wind_ned, (0.0, -5.0, 0.0), atol=1e-12)
    # the headwind blows from due north, the initial heading: (-1, 0, 0) NED at 1 m/s
    assert cases[1].direction == "headwind"
    np.testing.assert_array_equal(cases[1].wind_ned, (-1.0, 0.0, 0.0))
    np.testing.assert_allclose(cases[2].wind_ned, (-1 / math.sqrt(2), -1 / math.sqrt(2), 0.0),
                               atol=1e-12)  # 1 m/s quartering, from 45 deg
    assert sorted({c.speed for c in default_sweep(5.0, 2.5)}) == [0.0, 2.5, 5.0]
    assert [c.speed for c in default_sweep(4.0, 4.0)] == [0.0, 4.0, 4.0, 4.0]
    # calm air is still air; a vertical wind blows in every case, calm included
    np.testing.assert_array_equal(cases[0].wind_ned, (0.0, 0.0, 0.0))
    up = default_sweep(2.0, 1.0, vertical=-0.3)
    np.testing.assert_array_equal(up[0].wind_ned, (0.0, 0.0, -0.3))
    assert all(c.wind_ned[2] == -0.3 for c in up)


# ---------------------------------------------------------------------------- curriculum ramp
def test_the_uncertainty_ramp_is_in_the_half_open_unit_interval():
    """``uncertainty_ramp`` is the fraction of the run the curriculum widens over, in (0, 1]:
    1 (widening over the whole run) is accepted, 0 and 1.0000001 are refused."""
    from agents.training.hyperparams import load_hyperparams

    assert load_hyperparams(overrides={"uncertainty_ramp": 1})["uncertainty_ramp"] == 1
    assert load_hyperparams(overrides={"uncertainty_ramp": 1.0})["uncertainty_ramp"] == 1.0
    for bad in (0, 0.0, -0.5, 1.0000001):
        with pytest.raises(ValueError, match=r"uncertainty_ramp must be a number in \(0, 1\]"):
            load_hyperparams(overrides={"uncertainty_ramp": bad})


# ---------------------------------------------------------------------------- evaluation defaults
def test_the_suites_blow_the_env_s_vertical_wind_and_run_its_episode_length():
    """Without ``env_kwargs`` an evaluation uses the environment's own settings, not copies of
    them: the vertical wind of every suite episode is within the env's +/-0.5 m/s
    (``EpisodeConfig.wind_vertical_max``) and the episodes are the registered 1200 steps
    (120 s at 0.1 s). Zero commands in calm air leave the neutrally buoyant airship where it
    started (within 10 m of the station), so it runs to truncation."""
    from agents.evaluation.episodes import evaluate_policy_on_suite, run_episodes
    from agents.evaluation.suites import EpisodeSpec, make_suite
    from airship_gym.envs import MAX_EPISODE_STEPS

    assert EpisodeConfig.wind_vertical_max == 0.5 and MAX_EPISODE_STEPS == 1200
    specs = make_suite("smoke")
    vertical = np.array([s.wind_ned[2] for s in specs])
    assert np.all(np.abs(vertical) <= 0.5) and np.abs(vertical).max() > 0.25
    np.testing.assert_array_equal(
        vertical, [s.wind_ned[2] for s in make_suite("smoke", wind_vertical_max=0.5)])
    idle = _Constant([np.array([-1.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0])])
    rep = evaluate_policy_on_suite(idle, "smoke", progress=False, envelope=14.8)
    np.testing.assert_array_equal([e["wind_ned"][2] for e in rep["episodes"]], vertical)
    # each bin reports its own edges: 0-1, 1-2, ... m/s of the suite's 5 m/s, as fractions of
    # the envelope too
    bins = rep["by_wind_bin"]
    assert [(b["wind_low"], b["wind_high"]) for b in bins] == [
        (float(i), float(i + 1)) for i in range(len(bins))]
    for b in bins:
        assert b["fraction_of_envelope"] == pytest.approx([b["wind_low"] / 14.8,
                                                           b["wind_high"] / 14.8])
    calm = [EpisodeSpec(index=0, seed=3, wind_ned=(0.0, 0.0, 0.0), wind_speed=0.0, wind_bin=0)]
    ep = run_episodes(idle, calm)["episodes"][0]
    assert ep["steps"] == 1200 and ep["terminated"] is False


# ---------------------------------------------------------------------------- trim and rank
def test_the_station_keeping_trim_is_the_same_at_every_station():
    """The model has no preferred point (the state's position enters no force): the trim at a
    station ``p`` is the trim at the origin moved to ``p``, and the default station is the
    origin itself (3 m/s headwind from the north, and a quartering 2 m/s)."""
    import airship_gym as ag
    from airship_gym.analysis import trim_station_keeping

    model = ag.AirshipModel(ag.AirshipParams.as800(), "paper")
    for wind in ((-3.0, 0.0, 0.0), (-math.sqrt(2.0), -math.sqrt(2.0), 0.0)):
        base = trim_station_keeping(model, wind)
        np.testing.assert_array_equal(base.state[:3], (0.0, 0.0, 0.0))
        moved = trim_station_keeping(model, wind, position=(120.0, -35.0, -40.0))
        np.testing.assert_array_equal(moved.state[:3], (120.0, -35.0, -40.0))
        np.testing.assert_allclose(moved.state[3:], base.state[3:], atol=1e-10)
        np.testing.assert_allclose(moved.action, base.action, atol=1e-10)


def test_controllable_rank_is_relative_to_the_largest_singular_value():
    """With ``A = 0`` the controllability matrix is ``[B, 0, 0]``: singular values 1e6, 1 and
    1e-7 for ``B = diag(1e6, 1, 1e-7)``. At ``rel_tol`` 1e-10 the cut is 1e-4 (1e-10 x 1e6):
    rank 2. Scaling ``B`` by any factor scales every singular value alike: the rank stays 2
    (at 1e-8 the largest is 1e-2, the smallest 1e-15); a diagonal ``A`` with distinct entries
    and a ``B`` of ones is controllable (Vandermonde), rank 3."""
    from airship_gym.analysis.linearize import controllable_rank

    B = np.diag([1e6, 1.0, 1e-7])
    Z = np.zeros((3, 3))
    for c in (1.0, 1e-8, 1e8):
        assert controllable_rank(Z, c * B) == 2
    assert controllable_rank(Z, B, rel_tol=1e-14) == 3
    assert controllable_rank(Z, B, rel_tol=1e-7) == 2  # cut 0.1
    assert controllable_rank(Z, B, rel_tol=1e-5) == 1  # cut 10
    assert controllable_rank(np.diag([-1.0, -2.0, -3.0]), np.ones((3, 1))) == 3
    assert controllable_rank(np.diag([-1.0, -1.0, -3.0]), np.ones((3, 1))) == 2


# ---------------------------------------------------------------------------- observation
def test_each_observation_entry_by_hand():
    """Nose east (psi = 90 deg), level, 6 m north, 8 m east and 4 m below a station at
    (1, 2, -1): ahead 8 m, right -6 m (to port), down 4 m, scaled by 10 m. Body velocity
    (2, 1, 0.5) m/s is the heading-frame velocity when level, scaled by 5 m/s. A wind of
    3 m/s towards the east is (3, 0, 0) in the body: airspeed (-1, 1, 0.5), scaled by 5 m/s.
    Rates (0.1, -0.05, 0.2) rad/s scaled by 0.5 rad/s; the previous action clipped to +/-1.
    Then roll 0.3 and pitch -0.2 rad give their sines."""
    from airship_gym.envs.observation import observe

    x = np.zeros(12)
    x[:3] = (7.0, 10.0, 3.0)
    x[5] = math.pi / 2
    x[6:9] = (2.0, 1.0, 0.5)
    x[9:12] = (0.1, -0.05, 0.2)
    prev = np.array([0.5, -0.5, 0.0, 0.25, 0.0, -3.0, 2.0])
    obs = observe(x, station=(1.0, 2.0, -1.0), wind_ned=(0.0, 3.0, 0.0), prev_action=prev)
    expected = [0.8, -0.6, 0.4, 0.4, 0.2, 0.1, 0.0, 0.0, 0.2, -0.1, 0.4, -0.2, 0.2, 0.1,
                0.5, -0.5, 0.0, 0.25, 0.0, -1.0, 1.0]
    np.testing.assert_allclose(obs, expected, atol=2e-7)  # float32
    y = np.zeros(12)
    y[3:5] = (0.3, -0.2)
    obs = observe(y)
    np.testing.assert_allclose(obs[6:8], (math.sin(0.3), math.sin(-0.2)), atol=1e-7)
    np.testing.assert_array_equal(obs[:6], 0.0)


def test_the_bare_sensors_add_no_noise_and_the_default_start_check_allows_90_deg():
    """``SensorModel()`` is the bare model's: every standard deviation 0, so the default env
    observes exactly :func:`observe` of its state. Without an env's envelope a reset state is
    checked against roll and pitch of 90 deg: 89 deg passes, 91 deg is refused naming the
    limit."""
    from airship_gym.envs.avionics import SensorModel
    from airship_gym.envs.observation import observe
    from airship_gym.envs.sampling import check_options

    bare = SensorModel()
    assert all(getattr(bare, f) == 0.0 for f in ("position_horizontal", "position_vertical",
                                                   "velocity", "attitude", "rates",
                                                   "airspeed"))
    env = StationKeepingEnv()
    obs, _ = env.reset(seed=4, options={"wind_ned": (-2.0, 1.0, 0.0)})
    for _ in range(20):
        obs, *_ = env.step(np.zeros(7, dtype=np.float32))
    np.testing.assert_array_equal(obs, observe(env.state, env.station, env.wind_ned,
                                               env.prev_action))
    config = EpisodeConfig()
    ok = np.zeros(12)
    ok[3] = math.radians(89.0)
    check_options({"initial_state": ok}, config)
    bad = ok.copy()
    bad[4] = math.radians(91.0)
    with pytest.raises(ValueError, match=r"max_angle_deg \(90 deg\)"):
        check_options({"initial_state": bad}, config)


def test_the_parameter_table_gives_degrees_to_a_millionth():
    """``AirshipParams.table`` gives angles in degrees rounded to 1e-6: the AS800's fins at
    45, 135, 225 and 315 deg and its vectoring limits of +/-90 deg exactly; a stall angle of
    12.3456789 deg reads 12.345679."""
    import airship_gym as ag

    p = ag.AirshipParams.as800()
    rows = {r[0]: r for r in p.table()}
    assert rows["fin_angles"][1] == (45.0, 135.0, 225.0, 315.0)
    assert rows["vectoring_min"][1] == -90.0 and rows["vectoring_max"][1] == 90.0
    assert rows["fin_angles"][2] == "deg"
    q = p.replace(fin_stall_angle=math.radians(12.3456789))
    assert {r[0]: r for r in q.table()}["fin_stall_angle"][1] == 12.345679


# ---------------------------------------------------------------------------- normalizer
def test_the_policy_normalizer_by_hand():
    """``(obs - mean) / sqrt(var + eps)`` with ``eps = 1e-8``: a zero variance divides by
    1e-4 (1e-3 off the mean reads 10), a variance of 3e-8 by 2e-4 (reads 5), variance 4 by 2
    ((3 - 1) / 2 = 1); the network sees it clipped to +/-clip_obs (here 8)."""
    from stable_baselines3 import PPO

    from agents.controllers.ppo.policy import PPOPolicy

    model = PPO("MlpPolicy", StationKeepingEnv(), n_steps=64, batch_size=64, device="cpu")
    mean, var = np.zeros(21), np.ones(21)
    var[0], var[1], var[2], mean[2] = 0.0, 3e-8, 4.0 - 1e-8, 1.0
    pol = PPOPolicy(model, mean, var, clip_obs=8.0, epsilon=1e-8)
    obs = np.zeros(21)
    obs[:3] = (1e-3, 1e-3, 3.0)
    z = pol.normalize_unclipped(obs)
    np.testing.assert_allclose(z[:3], (10.0, 5.0, 1.0), rtol=1e-12)
    np.testing.assert_allclose(pol.normalizer_scale()[:3], (1e4, 5e3, 0.5), rtol=1e-12)
    np.testing.assert_allclose(pol.normalize(obs)[:3], (8.0, 5.0, 1.0), rtol=1e-6)
    assert pol.normalize_unclipped(np.zeros(24)).shape == (21,)  # a v1 observation, cut


def test_the_station_keeping_trim_faces_even_a_light_wind():
    """The default heading is the nose into the horizontal wind, ``atan2(-w_E, -w_N)``, at any
    speed above zero: pi/2 in 0.5 m/s from the east, pi/4 in 0.42 m/s from the north-east,
    and 0 in calm air."""
    import airship_gym as ag
    from airship_gym.analysis import trim_station_keeping

    model = ag.AirshipModel(ag.AirshipParams.as800())
    for wind, psi in (((0.0, -0.5, 0.0), math.pi / 2), ((-0.3, -0.3, 0.0), math.pi / 4),
                      ((0.0, 0.0, 0.0), 0.0)):
        assert trim_station_keeping(model, wind).state[5] == pytest.approx(psi, abs=1e-12)


def test_the_integrator_integrates_each_axis_measured_error():
    """One step of the compiled integrator at the station with unit sensor normals: each axis
    gains dt times its own position noise, 0.1 s x (0.3, 0.3, 0.5) m (the data file's GNSS
    horizontal and vertical standard deviations), in m s."""
    from airship_gym.envs import StationKeepingEnv
    from airship_gym.envs import kernels as K

    env = StationKeepingEnv(integrator=True, sensor_noise=True)
    E = np.zeros(K.E_SIZE)
    work = np.zeros(K.WORK_SHAPE)
    work[K._W_NOISE, :3] = 1.0
    K.integrate_error(E, env._C, work)
    np.testing.assert_allclose(E[K.E_INT:K.E_INT + 3], [0.03, 0.03, 0.05], rtol=0, atol=1e-15)


def test_reset_options_measure_a_start_from_the_origin_by_default():
    """``check_options`` takes the station at the origin unless told: a start 99.5 m south of
    it is inside the 100 m sphere, one 100.5 m south is refused, and with the station moved
    1 m south the first is 98.5 m away and the second 99.5 m."""
    from airship_gym import AirshipParams
    from airship_gym.envs.sampling import Envelope, EpisodeConfig, check_options

    cfg = EpisodeConfig()
    env100 = Envelope.of(AirshipParams.as800(), max_distance=100.0)
    near, far = np.zeros(12), np.zeros(12)
    near[0], far[0] = -99.5, -100.5
    check_options({"initial_state": near}, cfg, env100)
    with pytest.raises(ValueError, match="initial_state"):
        check_options({"initial_state": far}, cfg, env100)
    check_options({"initial_state": far}, cfg, env100, station=(-1.0, 0.0, 0.0))


def test_every_trim_converges_from_its_zero_start_alone(monkeypatch):
    """Each trim tries its force-balancing guess, then the zero start (level, zero action).
    With the guess taken away the zero start alone must find the same trim: to 1e-6 in state
    and action for the hover, level flight at 3 m/s and station keeping in a 2 m/s headwind
    (each a unique least-effort trim)."""
    import airship_gym as ag
    from airship_gym.analysis import trim as T

    model = ag.AirshipModel(ag.AirshipParams.as800())
    cases = ((T.trim_hover, (), {}), (T.trim_level_flight, (3.0,), {}),
             (T.trim_station_keeping, ((-2.0, 0.0, 0.0),), {}))
    first = [fn(model, *a, **k) for fn, a, k in cases]
    monkeypatch.setattr(T._Problem, "guess", lambda self: None)
    for (fn, a, k), ref in zip(cases, first, strict=True):
        res = fn(model, *a, **k)
        assert res.residual < 1e-9
        np.testing.assert_allclose(res.state, ref.state, atol=1e-6)
        np.testing.assert_allclose(res.action, ref.action, atol=1e-6)


def test_aerodynamic_terms_off_and_potential_by_hand():
    """``aerodynamics="off"`` (the paper's model): no aerodynamic force or torque in any state;
    ``"potential"``: no force and the ideal Munk moment ``-V_a x (M_v V_a)``, which for the
    spheroid's ``M_v = diag(a', b', b')`` and ``V_a = (u, v, w)`` is
    ``(0, (b' - a') u w, -(b' - a') u v)``."""
    import airship_gym as ag

    p = ag.AirshipParams.as800()
    x = state(N=2.0, phi=0.1, theta=-0.2, psi=0.5, u=2.0, v=-0.7, w=0.4, p=0.3, q=-0.2, r=0.1)
    u = np.array([10.0, 8.0, 0.3, 0.1, -0.1, 0.05, 1.0])
    wind = (1.0, -0.5, 0.2)
    off = ag.AirshipModel(p, aerodynamics="off").terms(x, u, wind)["F_a"]
    np.testing.assert_array_equal(off, np.zeros(6))
    pot = ag.AirshipModel(p, aerodynamics="potential").terms(x, u, wind)["F_a"]
    # airspeed in body axes: body velocity minus the wind turned into body axes
    c, s = math.cos, math.sin
    ph, th, ps = x[3], x[4], x[5]
    R = np.array([[c(th) * c(ps), c(th) * s(ps), -s(th)],
                  [s(ph) * s(th) * c(ps) - c(ph) * s(ps), s(ph) * s(th) * s(ps) + c(ph) * c(ps),
                   s(ph) * c(th)],
                  [c(ph) * s(th) * c(ps) + s(ph) * s(ps), c(ph) * s(th) * s(ps) - s(ph) * c(ps),
                   c(ph) * c(th)]])
    va = x[6:9] - R @ np.asarray(wind)
    a1, b1 = p.M_v[0, 0], p.M_v[1, 1]
    expect = (b1 - a1) * np.array([0.0, va[0] * va[2], -va[0] * va[1]])
    np.testing.assert_allclose(pot[:3], 0.0, atol=0)
    np.testing.assert_allclose(pot[3:], expect, rtol=1e-12, atol=1e-12)


def test_an_episode_config_s_turbulence_is_discretized_at_the_env_s_step_by_default():
    """``EpisodeConfig().dt`` is the env's default control period (0.1 s): a default config's
    handbook turbulence has the coefficients of a 0.1 s step, ``exp(-V dt / L_u)`` on ``u``."""
    from airship_gym.envs.sampling import CONTROL_PERIOD
    from airship_gym.simulation.wind import DrydenTurbulence

    assert EpisodeConfig().dt == StationKeepingEnv().dt == CONTROL_PERIOD == 0.1
    rng = np.random.default_rng(0)
    ep = sample_episode(rng, EpisodeConfig(wind_max=4.0, wind_vertical_max=0.0, turbulence=1.0),
                        np.zeros(3), None)
    ref = DrydenTurbulence(ep.wind_ned).coefficients(0.1)
    np.testing.assert_array_equal(ep.turbulence_coefficients, ref)


def test_counts_of_one_are_valid_hyperparameters_and_zero_is_not():
    """``n_envs``, ``n_steps``, ``batch_size`` and ``n_timesteps`` are positive integers: one
    env stepping 64 times in batches of 64 is a valid (if slow) configuration."""
    from agents.training.hyperparams import load_hyperparams

    hp = load_hyperparams(overrides={"n_envs": 1, "n_steps": 64, "batch_size": 64,
                                     "n_timesteps": 1})
    assert (hp["n_envs"], hp["n_timesteps"]) == (1, 1)
    hp = load_hyperparams(overrides={"n_envs": 2, "n_steps": 1, "batch_size": 1})
    assert (hp["n_steps"], hp["batch_size"]) == (1, 1)
    for key in ("n_envs", "n_steps", "batch_size", "n_timesteps"):
        with pytest.raises(ValueError, match=rf"{key} must be a positive integer"):
            load_hyperparams(overrides={key: 0})


def test_an_integrator_zone_below_a_metre_is_valid():
    """Any positive zone is a zone (0.5 m: integrate only very close to the station); zero
    and negative ones are refused."""
    env = StationKeepingEnv(integrator=True, integrator_zone=0.5)
    assert env.integrator_zone == 0.5
    for bad in (0.0, -1.0):
        with pytest.raises(ValueError, match="integrator_zone"):
            StationKeepingEnv(integrator=True, integrator_zone=bad)


def test_the_episode_return_is_the_sum_of_the_env_s_rewards():
    """``return`` of an evaluated episode is the sum of the rewards the env paid, summed here
    by a plain Gymnasium loop over the same episode (engines off in a 2 m/s wind, to the
    sphere's edge or the time limit)."""
    import gymnasium as gym

    from agents.controllers.base import ConstantPolicy
    from agents.evaluation.episodes import run_episodes
    from agents.evaluation.suites import EpisodeSpec

    pol = ConstantPolicy([-1.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    spec = EpisodeSpec(index=0, seed=11, wind_ned=(0.0, -2.0, 0.0), wind_speed=2.0, wind_bin=0)
    got = run_episodes(pol, [spec], max_episode_steps=300)["episodes"][0]
    env = gym.make("airship_gym/StationKeeping-v0", max_episode_steps=300)
    env.reset(seed=11, options={"wind_ned": np.array([0.0, -2.0, 0.0])})
    total, done = 0.0, False
    while not done:
        _, r, term, trunc, _ = env.step(pol.act(np.zeros(21)))
        total += r
        done = term or trunc
    assert got["return"] == pytest.approx(total, rel=1e-5)
    assert abs(total) > 1.0


def test_the_training_normalizer_takes_the_block_s_settings_over_sb3_s_defaults():
    """Without a ``normalize`` block: observations and rewards normalized, observations
    clipped at 10 (SB3's defaults, as the committed block writes them out); a block's
    ``clip_obs`` and ``norm_reward`` replace them; the discount is the block's ``gamma``."""
    from agents.training.train import make_training_env

    base = {"n_envs": 2, "gamma": 0.97}
    v = make_training_env(base, seed=0)
    assert (v.norm_obs, v.norm_reward, v.clip_obs, v.gamma) == (True, True, 10.0, 0.97)
    v = make_training_env({**base, "normalize": {"clip_obs": 5.0, "norm_reward": False}},
                          seed=0)
    assert (v.norm_obs, v.norm_reward, v.clip_obs) == (True, False, 5.0)


def test_a_start_at_exactly_the_largest_airspeed_is_accepted():
    """A start may move through the air at up to ``START_SPEED`` ("above" it is refused): 96 m/s
    north into a 4 m/s north wind is exactly 100 m/s of airspeed, accepted; 96.1 is refused."""
    from airship_gym.envs.sampling import START_SPEED

    assert START_SPEED == 100.0
    env = StationKeepingEnv()
    wind = [-4.0, 0.0, 0.0]
    env.reset(seed=0, options={"initial_state": state(u=96.0), "wind_ned": wind})
    with pytest.raises(ValueError, match="airspeed of 100.1 m/s"):
        env.reset(seed=0, options={"initial_state": state(u=96.1), "wind_ned": wind})


def test_termination_is_the_3d_distance_from_the_station_and_the_tilt_by_hand():
    """The compiled check: beyond ``max_distance`` (5 m here) in 3-D from a station off the
    origin, or ``|phi|``, ``|theta|`` beyond ``max_angle`` (0.5 rad); both bounds inclusive."""
    from airship_gym.envs.kernels import ATTITUDE, OUT_OF_RANGE, RUNNING, termination_code

    station = np.array([10.0, -20.0, -50.0])

    def code(d, phi=0.0, theta=0.0):
        x = np.zeros(12)
        x[:3] = station + np.asarray(d, dtype=float)
        x[3], x[4] = phi, theta
        return termination_code(x, station, 5.0, 0.5)

    for d in ((3.0, 4.0, 0.0), (0.0, 3.0, -4.0), (4.0, 0.0, 3.0), (2.0, 2.0, 2.0)):
        assert code(d) == RUNNING, d  # |d| = 5 exactly, or 3.46
    for d in ((0.0, 5.01, 0.0), (-5.01, 0.0, 0.0), (0.0, 0.0, -5.01), (3.0, 3.0, 2.9)):
        assert code(d) == OUT_OF_RANGE, d  # one axis alone, or 5.14 m in 3-D
    assert code((0.0, 0.0, 0.0), phi=0.5, theta=-0.5) == RUNNING
    assert code((0.0, 0.0, 0.0), phi=-0.51) == ATTITUDE
    assert code((0.0, 0.0, 0.0), theta=0.51) == ATTITUDE
    assert code((0.0, 6.0, 0.0), theta=0.51) == OUT_OF_RANGE  # the distance is checked first


def test_the_lqr_gain_of_a_double_integrator_is_its_closed_form():
    """``x'' = v`` with Bryson weights ``q_i = 1 / s_i^2``, ``rho = 1 / r^2``: the Riccati
    solution gives ``K = [sqrt(q1 / rho), sqrt(q2 / rho + 2 sqrt(q1 / rho))]``; with
    ``s = (2, 0.5)`` and ``r = 3`` that is ``[1.5, sqrt(39)]``."""
    from agents.controllers.lqr.policies import lqr_gain

    K = lqr_gain(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]),
                 state_scale=[2.0, 0.5], input_scale=[3.0])
    np.testing.assert_allclose(K, [[1.5, math.sqrt(39.0)]], rtol=1e-9)


def test_the_lqr_of_a_pair_with_an_uncontrollable_integrator_is_the_controllable_part_s():
    """The double integrator above beside a third state that no input moves and that does
    not move (``x3' = 0``, a pole at 0 on the imaginary axis: no stabilizing Riccati solution
    exists for the whole pair). The gain is the double integrator's closed form, with nothing
    on the third state, and in a rotated basis the same gain rotated; the loop keeps the
    uncontrollable pole at 0 and puts the other two where the closed form does."""
    from agents.controllers.lqr.policies import lqr_gain

    A = np.zeros((3, 3))
    A[0, 1] = 1.0
    B = np.array([[0.0], [1.0], [0.0]])
    K = lqr_gain(A, B, state_scale=[2.0, 0.5, 1.0], input_scale=[3.0])
    np.testing.assert_allclose(K, [[1.5, math.sqrt(39.0), 0.0]], rtol=1e-9, atol=1e-12)
    # s^2 + sqrt(39) s + 1.5 = 0, and the third pole at 0
    poles = np.sort_complex(np.linalg.eigvals(A - B @ K))
    expected = np.sort_complex(np.append(np.roots([1.0, math.sqrt(39.0), 1.5]), 0.0))
    np.testing.assert_allclose(poles, expected, atol=1e-9)
    # the same problem with the uncontrollable state coupled in a rotated basis: x = T z
    c, s = math.cos(0.3), math.sin(0.3)
    T = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    Kz = lqr_gain(T.T @ A @ T, T.T @ B, state_scale=[2.0, 0.5, 0.5], input_scale=[3.0])
    # weights are diagonal only in x; with q2 = q3 = 4 the rotation leaves Q = diag(1/4, 4, 4)
    Kx = lqr_gain(A, B, state_scale=[2.0, 0.5, 0.5], input_scale=[3.0])
    np.testing.assert_allclose(Kz, Kx @ T, rtol=1e-9, atol=1e-12)


def test_the_calm_hover_lqr_leaves_only_its_two_uncontrollable_poles_at_zero():
    """At the calm hover the fins do nothing and the tail motor alone moves the sideways
    motion, roll and yaw: rank 10 of 12. The schedule's gain there stabilizes the other ten
    modes and gives the two that no input moves no feedback (they stay at 0)."""
    from agents.controllers.lqr.policies import controllable_basis, design_schedule

    sch = design_schedule(wind_max=0.5)
    A, B, K = sch.A[0], sch.B[0], sch.K[0]
    T = controllable_basis(A, B)
    assert sch.speeds[0] == 0.0 and T.shape[1] == 10
    N = np.linalg.svd(np.eye(12) - T @ T.T)[0][:, :2]  # the uncontrollable directions
    np.testing.assert_allclose(K @ N, 0.0, atol=1e-9)
    s = np.linalg.eigvals(A - B @ K)
    s = s[np.argsort(-s.real)]
    np.testing.assert_allclose(s[:2], 0.0, atol=1e-7)
    assert np.all(s[2:].real < -0.05)

def test_a_start_is_measured_from_the_station_at_the_origin_unless_one_is_given():
    """``Envelope.check_state``: 99.5 m from the origin is inside the 100 m sphere, 100 m is
    on it (refused); the same start from a station 1 m north is 100.5 m away."""
    env = StationKeepingEnv()
    x = np.zeros(12)
    x[0] = -99.5
    env.envelope.check_state(x, "start")
    with pytest.raises(ValueError, match=r"start starts 100\.5 m from the station"):
        env.envelope.check_state(x, "start", station=(1.0, 0.0, 0.0))
    x[0] = 100.0
    with pytest.raises(ValueError, match=r"start starts 100 m from the station"):
        env.envelope.check_state(x, "start")


def test_the_envelope_terminates_at_90_deg_of_roll_or_pitch_by_default():
    from airship_gym import AirshipParams
    from airship_gym.envs.sampling import Envelope

    for e in (Envelope.of(AirshipParams.as800()), Envelope(wind_horizontal=10.0,
                                                        wind_vertical=2.0)):
        assert e.max_angle == math.pi / 2 and e.max_distance == math.inf


def _episode_parts(env, seed):
    """What an episode of ``env`` seeded ``seed`` holds: wind, start, airship, gust."""
    env.reset(seed=seed)
    ep, p = env.episode, env.params
    g = ep.gust
    return (ep.wind_ned.copy(), ep.initial_state.copy(),
            {n: (p.heaviness if n == "heaviness" else getattr(p, n)) for n in env.parameters.names},
            None if g is None else (g.amplitude, g.rise_time, tuple(g.direction_ned),
                                    g.start_time, g.hold_time))


def test_each_part_of_an_episode_reads_its_own_slice_of_the_uniforms():
    """One ``random(n)`` per episode, ``n = 8 + 14 + 6``: the wind reads uniforms 0-2, the start
    3-7, the airship 8-21 (one per field, in the file's order) and the gust 22-27, each by its
    formula from the same generator (Gymnasium's seeding); so a wider wind range leaves the
    airship, the start and the gust of a seed as they were, and narrower airship ranges the
    wind, the start and the gust."""
    from gymnasium.utils import seeding

    kw = {"randomize": True, "gusts": {"random": {"probability": 1.0}}}
    env = StationKeepingEnv(**kw)
    dist, gusts = env.parameters, env.config.gusts
    assert env.config.n_uniforms == 8 + 14 + 6 and dist.n_uniforms == 14
    for seed in (11, 12):
        wind, start, airship, gust = _episode_parts(env, seed)
        z = seeding.np_random(seed)[0].random(28)
        speed, direction = 5.0 * z[0], math.pi * (2 * z[1] - 1)
        np.testing.assert_allclose(wind, [speed * math.cos(direction), speed * math.sin(direction),
                                          0.5 * (2 * z[2] - 1)], rtol=0, atol=1e-12)
        rho, bearing = 10.0 * math.sqrt(z[3]), math.pi * (2 * z[4] - 1)
        np.testing.assert_allclose(start[:6], [rho * math.cos(bearing), rho * math.sin(bearing),
                                               3.0 * (2 * z[5] - 1), 0, 0,
                                               math.pi * (2 * z[6] - 1)], rtol=0, atol=1e-12)
        assert np.any(start[6:9] != 0) == (z[7] < 0.5)  # drifting with the wind, or at rest
        for i, name in enumerate(dist.names):
            lo, hi = dist.ranges[name]
            assert airship[name] == pytest.approx(lo + z[8 + i] * (hi - lo), rel=1e-12), name
        zg = z[22:28]
        f = 0.2 * (2 * zg[5] - 1)
        assert gust[0] == pytest.approx(0.5 + 1.5 * zg[1], rel=1e-12)
        assert gust[1] == pytest.approx(2.0 + 8.0 * zg[2], rel=1e-12)
        np.testing.assert_allclose(gust[2], [math.sqrt(1 - f * f) * math.cos(2 * math.pi * zg[0]),
                                             math.sqrt(1 - f * f) * math.sin(2 * math.pi * zg[0]),
                                             f], rtol=0, atol=1e-12)
        assert (gust[3], gust[4]) == (pytest.approx(20 + 60 * zg[3], rel=1e-12),
                                      pytest.approx(5 + 25 * zg[4], rel=1e-12))
        d = gusts.draw(zg)  # the distribution's own draw of those uniforms
        assert gust == (d.amplitude, d.rise_time, tuple(d.direction_ned), d.start_time,
                        d.hold_time)
        # another wind range: the same airship, start and gust; the speed scaled
        w2, s2, a2, g2 = _episode_parts(StationKeepingEnv(wind_max=2.0, **kw), seed)
        assert a2 == airship and g2 == gust and np.array_equal(s2[:6], start[:6])
        np.testing.assert_allclose(w2[:2], wind[:2] * 2.0 / 5.0, rtol=1e-12, atol=0)
        # another airship range: the same wind, start and gust; J_x alone moves
        narrow = StationKeepingEnv(parameter_ranges={"J_x": (40.0, 42.0)}, **kw)
        w3, s3, a3, g3 = _episode_parts(narrow, seed)
        assert np.array_equal(w3, wind) and np.array_equal(s3, start) and g3 == gust
        assert a3["J_x"] == pytest.approx(40.0 + 2.0 * z[8 + dist.names.index("J_x")], rel=1e-12)
        assert {k: v for k, v in a3.items() if k != "J_x"} == {
            k: v for k, v in airship.items() if k != "J_x"}
