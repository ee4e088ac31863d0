"""Property-based fuzz of the public entry points (hypothesis, fixed seed, bounded time).

Each test draws inputs, good and bad, and holds the entry point to its contract: a bad input
raises ``ValueError`` or ``TypeError`` naming the argument; an accepted input gives finite
results (or a flagged divergence). Where the contract has a documented boundary (the wind
envelope, the start limits, the longest step) the test computes it independently and checks
that the input is accepted exactly when it lies inside.
"""

from __future__ import annotations

import copy
import inspect
import io
import math
import re
from contextlib import redirect_stderr
from pathlib import Path
from unittest import mock

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from airship_gym import AirshipParams
from airship_gym.dynamics import AirshipModel, core
from airship_gym.envs import StationKeepingEnv
from airship_gym.envs.vector import StationKeepingVectorEnv
from airship_gym.simulation.simulator import Simulator
from tests.helpers import load_script

ROOT = Path(__file__).resolve().parent.parent
P0 = AirshipParams.as800()
FUZZ = settings(max_examples=80, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
FEW = settings(FUZZ, max_examples=12)

# The envelope by hand, from the AS800's values (not from the code under test): 0.9 of
# thrust = axial drag, 2 x 25 N = 1/2 1.225 24^(2/3) 0.045 V^2, and of vectored thrust =
# cross-flow drag, 2 x 25 N = 1/2 1.225 0.73 (pi 9 2.25 / 4) w^2.
WIND_H = 0.9 * math.sqrt(50.0 / (0.5 * 1.225 * 24.0 ** (2 / 3) * 0.045))
WIND_V = 0.9 * math.sqrt(50.0 / (0.5 * 1.225 * 0.73 * math.pi * 9.0 * 2.25 / 4.0))
MAX_DISTANCE, MAX_ANGLE, START_SPEED, START_RATE = 100.0, math.radians(60.0), 100.0, 20.0

ENV = StationKeepingEnv()
ENV.reset(seed=0)

def mix(*strategies):
    """Each of ``strategies`` with the same chance (``one_of`` would weigh the branches of a
    nested ``one_of`` one by one)."""
    return st.integers(0, len(strategies) - 1).flatmap(lambda i: strategies[i])


not_a_number = st.one_of(
    st.text(max_size=4), st.booleans(), st.none(), st.binary(max_size=2),
    st.complex_numbers(max_magnitude=10.0), st.lists(st.floats(), max_size=2),
    st.dictionaries(st.text(max_size=2), st.integers(), max_size=1),
    st.sampled_from([math.nan, math.inf, -math.inf, np.float32("nan")]))
not_a_flag = st.one_of(st.text(max_size=5), st.integers(-2, 2), st.none(),
                       st.floats(allow_nan=True), st.lists(st.booleans(), max_size=2))


def names(exc: BaseException, name: str) -> bool:
    event("refused")
    return isinstance(exc, (TypeError, ValueError)) and name in str(exc)


def accepted() -> None:
    event("accepted")


def flies_finite(env, steps: int, actions) -> bool:
    for k in range(steps):
        obs, r, term, _, info = env.step(actions[k % len(actions)])
        if not (np.isfinite(obs).all() and math.isfinite(r)):
            return bool(info["diverged"])
        if abs(r) > 1e4 and not info["diverged"]:
            return False
        if term:
            break
    return True


actions_ok = hnp.arrays(np.float32, (4, 7), elements=st.floats(-3.0, 3.0, width=32))


# ---------------------------------------------------------------------------- env constructor
NUMERIC = {"wind_max": (0.0, 13.0), "wind_vertical_max": (0.0, 2.3), "dt": (0.02, 1.0),
           "radius": (0.5, 20.0), "max_angle_deg": (10.0, 89.0),
           "offset_horizontal": (0.0, 20.0), "offset_vertical": (0.0, 8.0),
           "drift_probability": (0.0, 1.0)}
FLAGS = ("randomize", "command_delay", "integrator")


@FUZZ
@given(name=st.sampled_from(sorted(NUMERIC)), value=not_a_number)
def test_a_numeric_argument_that_is_not_a_real_number_is_refused_naming_it(name, value):
    with pytest.raises((TypeError, ValueError)) as info:
        StationKeepingEnv(**{name: value})
    assert names(info.value, name)


@FUZZ
@given(name=st.sampled_from(FLAGS), value=not_a_flag)
def test_a_flag_that_is_not_a_bool_is_refused_naming_it(name, value):
    with pytest.raises(TypeError) as info:
        StationKeepingEnv(**{name: value})
    assert names(info.value, name)


@FUZZ
@given(name=st.sampled_from(sorted(NUMERIC)), value=st.floats(-1e6, 1e6))
def test_a_numeric_argument_out_of_range_is_refused_naming_it(name, value):
    inside = {"wind_max": 0 <= value <= WIND_H, "wind_vertical_max": 0 <= value <= WIND_V,
              "dt": 1e-6 <= value <= 5000, "radius": 0 < value < MAX_DISTANCE,
              "max_angle_deg": 0 < value < 90, "drift_probability": 0 <= value <= 1,
              "offset_horizontal": 0 <= value and math.hypot(value, 3.0) < MAX_DISTANCE,
              "offset_vertical": 0 <= value and math.hypot(10.0, value) < MAX_DISTANCE}[name]
    if inside:
        StationKeepingEnv(**{name: value})
        accepted()
    else:
        with pytest.raises(ValueError) as info:
            StationKeepingEnv(**{name: value})
        assert names(info.value, name)


@FEW
@given(kw=st.fixed_dictionaries({}, optional={
    **{k: st.floats(*r) for k, r in NUMERIC.items()},
    **{k: st.booleans() for k in FLAGS},
    "turbulence": st.one_of(st.none(), st.floats(0.0, 2.5)), "gusts": st.booleans(),
    "actuators": st.booleans(), "sensor_noise": st.one_of(st.booleans(), st.floats(0.0, 3.0)),
    "formulation": st.sampled_from(["kirchhoff", "paper"]),
    "wind_distribution": st.sampled_from(["speed", "disc"])}),
    seed=st.integers(0, 2**31), actions=actions_ok)
def test_an_accepted_configuration_starts_inside_and_flies_finite(kw, seed, actions):
    env = StationKeepingEnv(**kw)
    _, info = env.reset(seed=seed)
    x = env.state
    assert info["distance"] < env.max_distance
    assert abs(x[3]) < env.max_angle and abs(x[4]) < env.max_angle
    assert flies_finite(env, 12, actions)


# ---------------------------------------------------------------------------- env reset, step
finite_or_not = st.one_of(st.floats(-500.0, 500.0),
                          st.sampled_from([math.nan, math.inf, -math.inf, 1e300]))


def wind_inside(w) -> bool:
    return bool(np.all(np.isfinite(w)) and math.hypot(w[0], w[1]) <= WIND_H
                and abs(w[2]) <= WIND_V)


def start_inside(x, w) -> bool:
    if not np.all(np.isfinite(x)):
        return False
    S = np.array(core.dcm_ned_to_body(x[3], x[4], x[5])).reshape(3, 3)
    return bool(np.linalg.norm(x[:3]) < MAX_DISTANCE and abs(x[3]) < MAX_ANGLE
                and abs(x[4]) < MAX_ANGLE and np.linalg.norm(x[6:9]) <= START_SPEED
                and np.linalg.norm(x[9:12]) <= START_RATE
                and np.linalg.norm(x[6:9] - S @ w) <= START_SPEED)


@FUZZ
@given(w=hnp.arrays(np.float64, 3, elements=mix(st.floats(-20.0, 20.0), finite_or_not)),
       actions=actions_ok)
def test_a_reset_wind_is_accepted_exactly_inside_the_envelope(w, actions):
    if wind_inside(w):
        _, info = ENV.reset(seed=1, options={"wind_ned": w})
        assert np.array_equal(info["wind_ned"], w) and flies_finite(ENV, 6, actions)
        accepted()
    else:
        with pytest.raises(ValueError) as info:
            ENV.reset(seed=1, options={"wind_ned": w})
        assert names(info.value, "options['wind_ned']")


@FUZZ
@given(x=hnp.arrays(np.float64, 12, elements=mix(st.floats(-150.0, 150.0),
                                                 st.floats(-1.2, 1.2), finite_or_not)),
       actions=actions_ok)
def test_a_reset_start_is_accepted_exactly_inside_the_limits(x, actions):
    w = np.zeros(3)
    if start_inside(x, w):
        ENV.reset(seed=2, options={"initial_state": x, "wind_ned": w})
        assert np.array_equal(ENV.state, x) and flies_finite(ENV, 6, actions)
        accepted()
    else:
        with pytest.raises(ValueError) as info:
            ENV.reset(seed=2, options={"initial_state": x, "wind_ned": w})
        assert names(info.value, "options['initial_state']")


REAL, OTHER = (np.float32, np.float64, np.int64), (np.complex128, np.complex64, np.bool_)
#: Elements of each dtype: moderate values (the dynamics stay finite).
ELEMENTS = {np.float32: st.floats(-50, 50, width=32), np.float64: st.floats(-50, 50),
            np.int64: st.integers(-50, 50), np.complex128: st.complex_numbers(max_magnitude=50),
            np.complex64: st.complex_numbers(max_magnitude=50, width=64),
            np.bool_: st.booleans()}


def _poison(a: np.ndarray, where: int, value: float) -> np.ndarray:
    if a.dtype.kind == "f" and a.size:
        a = a.copy()
        a.flat[where % a.size] = value
    return a


def arrays(shape, other_shapes):
    """Arrays: half of them real of ``shape``, the others of another dtype or shape; a third
    of the float ones with a NaN or inf."""
    dtype = mix(st.sampled_from(REAL), st.sampled_from(OTHER))
    shapes = mix(st.just(shape), st.sampled_from(other_shapes))
    plain = st.tuples(dtype, shapes).flatmap(
        lambda t: hnp.arrays(t[0], t[1], elements=ELEMENTS[t[0]]))
    return st.tuples(plain, st.integers(0, 2), st.integers(0, 99),
                     st.sampled_from([np.nan, np.inf, -np.inf])).map(
        lambda t: _poison(t[0], t[2], t[3]) if t[1] == 0 else t[0])


def real_finite(a: np.ndarray) -> bool:
    return a.dtype.kind in "fi" and bool(np.isfinite(a.astype(np.float64)).all())


@FUZZ
@given(a=arrays((7,), [(6,), (1, 7), (8,)]),
       junk=st.one_of(st.none(), st.text(max_size=3), st.lists(st.complex_numbers(), min_size=7,
                                                               max_size=7)))
def test_an_action_is_accepted_exactly_when_it_is_seven_real_numbers(a, junk):
    ENV.reset(seed=3)
    if real_finite(a) and a.shape == (7,):
        obs, r, *_ = ENV.step(a)
        assert np.isfinite(obs).all() and math.isfinite(r)
        accepted()
    else:
        with pytest.raises((TypeError, ValueError)) as info:
            ENV.step(a)
        assert names(info.value, "action")
    with pytest.raises((TypeError, ValueError)) as info:
        ENV.step(junk)
    assert names(info.value, "action")


@FUZZ
@given(seed=st.one_of(st.integers(-5, -1), st.floats(), st.text(max_size=3), st.booleans(),
                      st.lists(st.integers(0, 3), max_size=2)))
def test_a_seed_that_is_not_an_int_ge_0_is_refused(seed):
    with pytest.raises((TypeError, ValueError)) as info:
        ENV.reset(seed=seed)
    assert names(info.value, "seed")


# ---------------------------------------------------------------------------- vector env
VEC = StationKeepingVectorEnv(4)
VEC.reset(seed=0)


@FUZZ
@given(W=hnp.arrays(np.float64, (4, 3), elements=mix(st.floats(-9.0, 9.0), st.floats(-1.0, 1.0),
                                                    st.floats(-15.0, 15.0), finite_or_not)))
def test_vector_reset_checks_every_row_before_touching_any(W):
    bad = [i for i in range(4) if not wind_inside(W[i])]
    before = VEC._E.copy()
    if not bad:
        VEC.reset(seed=4, options={"wind_ned": W})
        assert np.array_equal(VEC.winds_ned, W)
        accepted()
        return
    with pytest.raises(ValueError) as info:
        VEC.reset(seed=4, options={"wind_ned": W})
    assert names(info.value, f"options['wind_ned'][{bad[0]}] (sub-environment {bad[0]})")
    assert np.array_equal(VEC._E, before)


@FUZZ
@given(A=arrays((4, 7), [(3, 7), (4, 6)]))
def test_vector_actions_are_accepted_exactly_when_real_of_shape_n_by_7(A):
    VEC.reset(seed=5)
    before = VEC.states
    if real_finite(A) and A.shape == (4, 7):
        obs, r, *_ = VEC.step(A)
        assert np.isfinite(obs).all() and np.isfinite(r).all()
        accepted()
    else:
        with pytest.raises((TypeError, ValueError)) as info:
            VEC.step(A)
        assert names(info.value, "actions") and np.array_equal(VEC.states, before)


# ---------------------------------------------------------------------------- model, simulator
MODEL = AirshipModel()


@FUZZ
@given(which=st.integers(0, 2), data=st.data())
def test_model_input_is_accepted_exactly_when_real_finite_and_shaped(which, data):
    args = [np.zeros(12), np.zeros(7), np.zeros(3)]
    n = args[which].shape[0]
    a = data.draw(arrays((n,), [(n - 1,), (2, n), (2, n + 1)]))
    args[which] = a
    if real_finite(a) and a.shape[-1] == n:
        assert np.isfinite(MODEL.derivatives(*args)).all()
        accepted()
    else:
        with pytest.raises((TypeError, ValueError)) as info:
            MODEL.derivatives(*args)
        assert names(info.value, ("state", "action", "wind_ned")[which])


@FUZZ
@given(dt=mix(st.floats(1e-3, 5000.0), st.floats(-10.0, 1e4), st.floats(1e4, 1e308),
             not_a_number))
def test_a_simulator_step_is_accepted_exactly_up_to_5000_s(dt):
    ok = isinstance(dt, float) and math.isfinite(dt) and 0 < dt <= 5000.0
    if ok:
        if dt <= 2.0:  # only short steps are flown here (5000 s take a second)
            s = Simulator(dt=dt)
            s.step(np.array([5.0, 5.0, 0.3, 0, 0, 0, 0]))
            assert s.diverged or np.isfinite(s.state).all()
        else:
            Simulator(dt=dt)
        accepted()
    else:
        with pytest.raises((TypeError, ValueError)) as info:
            Simulator(dt=dt)
        assert names(info.value, "dt")


# ---------------------------------------------------------------------------- parameter files
FIELDS = [r[0] for r in P0.table() if r[0] not in ("fin_angles",)]
AS800 = (ROOT / "airship_gym" / "data" / "as800.yaml").read_text()


@FUZZ
@given(field=st.sampled_from(FIELDS), value=not_a_number)
def test_a_parameter_that_is_not_a_real_number_is_refused_naming_it(field, value):
    with pytest.raises((TypeError, ValueError)) as info:
        P0.replace(**{field: value})
    assert names(info.value, field)


@FUZZ
@given(cut=mix(st.integers(0, len(AS800) - 1),
              st.integers(AS800.index("tail_thrust_max:"), len(AS800) - 1)))
def test_a_truncated_parameter_file_loads_whole_or_names_itself(tmp_path_factory, cut):
    p = tmp_path_factory.mktemp("cut") / "cut.yaml"
    p.write_text(AS800[:cut])
    try:
        loaded = AirshipParams.from_file(p)
    except (TypeError, ValueError) as exc:
        assert str(exc).startswith("cut.yaml: ")
        event("refused")
        return
    accepted()
    # only a cut after the last parameter (the actuator and sensor groups follow) loads
    assert cut >= AS800.index("\n", AS800.index("tail_thrust_max:")) and loaded == P0


# ---------------------------------------------------------------------------- scripts
CLOSED_LOOP = load_script("closed_loop")


class _Work(Exception):
    pass


def _start_work(*args, **kwargs):
    raise _Work


@FUZZ
@given(step=mix(st.floats(0.1, 5.0), st.floats(-2.0, 10.0),
               st.sampled_from([math.nan, math.inf, 0.0])),
       wind_max=mix(st.floats(5.0, 13.0), st.floats(-2.0, 20.0),
                    st.sampled_from([math.nan, math.inf])),
       settle=mix(st.floats(0.1, 500.0), st.floats(-10.0, 1.0),
                  st.sampled_from([math.nan, math.inf])))
def test_closed_loop_arguments_are_checked_before_the_work(tmp_path_factory, step, wind_max,
                                                            settle):
    ok = (math.isfinite(wind_max) and 0 <= wind_max <= WIND_H and math.isfinite(step)
          and step > 0 and (wind_max == 0 or step <= wind_max) and math.isfinite(settle)
          and settle >= 0.1)
    argv = ["--step", repr(step), "--wind-max", repr(wind_max), "--settle", repr(settle),
            "--no-lqr", "--out", str(tmp_path_factory.mktemp("out"))]
    err = io.StringIO()
    with mock.patch.object(CLOSED_LOOP, "load_policy", _start_work), redirect_stderr(err):
        if ok:
            with pytest.raises(_Work):
                CLOSED_LOOP.main(argv)
            accepted()
        else:
            with pytest.raises(SystemExit) as info:
                CLOSED_LOOP.main(argv)
            assert info.value.code == 2
            assert re.search(r"--(step|wind-max|settle) ", err.getvalue())
            event("refused")


# ---------------------------------------------------------------------------- every v1 argument
import gymnasium as gym  # noqa: E402

from airship_gym.envs import ROBUST_ENV_ID  # noqa: E402
from airship_gym.envs.sampling import OPTION_KEYS  # noqa: E402

#: Every keyword argument of the env (``gym.make`` of ``v1`` takes them all).
ENV_ARGS = list(inspect.signature(StationKeepingEnv).parameters)
#: Any value at all: numbers of every size and kind, strings, containers, objects.
junk = st.one_of(
    not_a_number, st.integers(-10**30, 10**30), st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-1e3, 1e3), st.tuples(st.floats(-50, 50), st.floats(-50, 50)),
    st.lists(st.one_of(st.integers(-3, 3), st.text(max_size=2)), max_size=4),
    st.dictionaries(st.sampled_from(["random", "scale", "probability", "tau", "x", "J_x"]),
                    st.one_of(st.floats(-2, 2), st.booleans(), st.none(), st.text(max_size=2)),
                    max_size=2),
    st.sampled_from([object(), np.zeros(3), np.array(["a"]), np.float32(0.5), np.int64(3),
                     (0.1, 0.05), {"J_x": (50.0, 30.0)}, {"J_x": None}, 10**400, -0.0,
                     5e-324, 1e-7, 10**9, 2**63, [10**30] * 7, "0.1", 1j]))

V1_FUZZ = settings(FUZZ, max_examples=60)


def _named(exc: BaseException, *candidates: str) -> bool:
    event("refused")
    return isinstance(exc, (TypeError, ValueError)) and any(c in str(exc) for c in candidates)


def _flies(env, steps: int = 3) -> None:
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs) or np.isfinite(obs).all()
    for _ in range(steps):
        obs, r, term, trunc, info = env.step(np.zeros(7, dtype=np.float32))
        assert (np.isfinite(obs).all() and math.isfinite(r)) or info["diverged"]
        if term or trunc:
            break


@V1_FUZZ
@given(name=st.sampled_from(ENV_ARGS), value=junk)
def test_every_v1_argument_is_refused_naming_itself_or_accepted_and_flies(name, value):
    """Any value of any argument of ``StationKeeping-v1``: ``TypeError``/``ValueError`` naming
    the argument, or an env that resets and steps finite (or flags its divergence)."""
    kw = {name: value}
    if name == "privileged_airship" and value is True:
        kw["privileged"] = True
    try:
        if name == "render_mode" and not isinstance(value, str | type(None)):
            # Gymnasium's make reads a render_mode itself before the env does (and calls
            # str methods on it): the env's own check is what this project answers for
            env = StationKeepingEnv(**{**gym.spec(ROBUST_ENV_ID).kwargs, **kw})
        else:
            env = gym.make(ROBUST_ENV_ID, **kw)
    except Exception as exc:  # noqa: BLE001 (the contract is what is raised)
        assert _named(exc, name), f"{name}={value!r}: {type(exc).__name__}: {exc}"
        return
    accepted()
    _flies(env)


option_value = mix(junk, hnp.arrays(np.float64, 3, elements=st.floats(-3, 3)),
                   hnp.arrays(np.float64, 12, elements=st.floats(-0.5, 0.5)),
                   st.sampled_from([None, 1.0, 0.0, 0.5, True, False, {"random": {}},
                                    {"scale": 0.5}, AirshipParams.as800(),
                                    AirshipParams.as800().with_heaviness(0.05)]))
V1 = gym.make(ROBUST_ENV_ID)
V1.reset(seed=0)


@V1_FUZZ
@given(options=st.dictionaries(st.one_of(st.sampled_from(OPTION_KEYS), st.text(max_size=3)),
                               option_value, max_size=3))
def test_every_v1_reset_option_is_refused_naming_itself_or_honoured(options):
    """Reset options of ``v1`` (its drawn airship, turbulence and gusts on): refused naming
    the option (before the episode changes) or an episode that flies; a given wind or start
    is the episode's own."""
    before = V1.unwrapped.state.copy()
    try:
        _, info = V1.reset(seed=3, options=options)
    except Exception as exc:  # noqa: BLE001
        bad = [k for k in options if k not in OPTION_KEYS]
        assert _named(exc, "options", *map(str, bad)), f"{options!r}: {exc!r}"
        assert np.array_equal(V1.unwrapped.state, before)
        return
    accepted()
    if isinstance(options.get("wind_ned"), np.ndarray):
        assert np.array_equal(info["wind_ned"], options["wind_ned"])
    if isinstance(options.get("initial_state"), np.ndarray):
        assert np.array_equal(V1.unwrapped.state, options["initial_state"])
    _flies(V1, 2)


# ---------------------------------------------------------------------------- vector env, SB3
VEC_ARGS = {"num_envs": 2, "max_episode_steps": 5, "autoreset_mode": "NextStep",
            "render_mode": None, "render_envs": 1, "num_threads": 1}


@FUZZ
@given(name=st.sampled_from(sorted(VEC_ARGS)), value=junk)
def test_every_vector_env_argument_is_refused_naming_itself_or_accepted(name, value):
    kw = {**VEC_ARGS, name: value}
    if name == "num_envs" and isinstance(value, (int, np.integer)) and 64 < value <= 10**6:
        value = kw[name] = 64  # accepted, but gigabytes at the top: the limit is tested below
    try:
        venv = StationKeepingVectorEnv(**kw)
    except Exception as exc:  # noqa: BLE001
        assert _named(exc, name), f"{name}={value!r}: {exc!r}"
        return
    accepted()
    obs, _ = venv.reset(seed=0)
    assert obs.shape == (venv.num_envs, 21) and np.isfinite(obs).all()


def test_the_vector_env_refuses_more_than_a_million_airships_before_any_array():
    from airship_gym.envs.vector import MAX_NUM_ENVS

    assert MAX_NUM_ENVS == 10**6
    for n in (10**6 + 1, 10**9):
        with pytest.raises(ValueError, match=r"num_envs must be an integer in \[1, 1e\+06\]"):
            StationKeepingVectorEnv(n)
        with pytest.raises(ValueError, match=r"num_envs must be an integer in \[1, 1e\+06\]"):
            gym.make_vec("airship_gym/StationKeeping-v0", num_envs=n,
                         vectorization_mode="vector_entry_point")


index = st.one_of(st.none(), st.integers(-6, 6), st.lists(st.integers(-6, 6), max_size=3),
                  junk)


def _index_ok(indices, n: int) -> list[int] | None:
    """The rows ``indices`` names by hand (None where it is not valid)."""
    if indices is None:
        return list(range(n))
    if isinstance(indices, (bool, np.bool_, str, bytes, dict, float)):
        return None
    items = [indices] if isinstance(indices, (int, np.integer)) else indices
    if not isinstance(items, (list, tuple, np.ndarray)):
        return None
    if any(isinstance(i, (bool, np.bool_)) or not isinstance(i, (int, np.integer))
           for i in items):
        return None
    if any(not -n <= int(i) < n for i in items):
        return None
    return [int(i) % n for i in items]


@FUZZ
@given(indices=index, attr=st.sampled_from(["state", "elapsed_steps", "dt", "np_random_seed"]))
def test_sb3_indices_are_rows_in_range_or_refused_naming_indices(sb3_env, indices, attr):
    """``get_attr``, ``env_method('get_wrapper_attr')`` and ``env_is_wrapped`` take None, an
    int or ints in ``[-N, N)`` (as ``DummyVecEnv``'s list); others raise naming ``indices``."""
    rows = _index_ok(indices, sb3_env.num_envs)
    calls = (lambda: sb3_env.get_attr(attr, indices),
             lambda: sb3_env.env_method("get_wrapper_attr", attr, indices=indices),
             lambda: sb3_env.env_is_wrapped(object, indices))
    for call in calls:
        if rows is None:
            with pytest.raises((TypeError, ValueError)) as info:
                call()
            assert _named(info.value, "indices")
        else:
            out = call()
            assert len(out) == len(rows)
            accepted()
    if rows is not None and attr == "elapsed_steps":
        assert sb3_env.get_attr(attr, indices) == [0] * len(rows)


@FUZZ
@given(attr=st.one_of(st.text(max_size=6), st.sampled_from(["state", "dt", "radius",
                                                            "metadata", "_E", "spec"])))
def test_sb3_attributes_are_served_or_refused_as_attribute_errors(sb3_env, attr):
    try:
        out = sb3_env.get_attr(attr)
    except AttributeError as exc:
        assert repr(attr) in str(exc) or attr in str(exc)
        event("refused")
        return
    assert len(out) == sb3_env.num_envs
    accepted()
    with pytest.raises(AttributeError, match="cannot set"):
        sb3_env.set_attr(attr, 1.0)


@FUZZ
@given(seed=st.one_of(st.integers(-3, 2**40), junk))
def test_sb3_seed_is_an_int_ge_0_or_refused_before_the_seeds_change(sb3_env, seed):
    before = list(sb3_env._seeds)
    ok = seed is None or (isinstance(seed, (int, np.integer)) and not isinstance(seed, bool)
                          and seed >= 0)
    if ok:
        seeds = sb3_env.seed(seed)
        if seed is not None:
            assert seeds == [int(seed) + i for i in range(sb3_env.num_envs)]
        sb3_env.reset()
        accepted()
    else:
        with pytest.raises((TypeError, ValueError)) as info:
            sb3_env.seed(seed)
        assert _named(info.value, "seed") and sb3_env._seeds == before


@FUZZ
@given(options=st.one_of(
    st.dictionaries(st.one_of(st.sampled_from([*OPTION_KEYS, "reset_mask"]), st.text(max_size=2)),
                    option_value, max_size=2),
    st.lists(st.one_of(st.none(), st.dictionaries(st.sampled_from(OPTION_KEYS), option_value,
                                                  max_size=1)), max_size=3),
    junk))
def test_sb3_options_are_honoured_or_refused_naming_them(sb3_env, options):
    """``set_options``: refused naming ``options`` before anything changes, or each airship's
    first observation after ``reset`` is the single env's with those options."""
    before = copy.deepcopy(sb3_env._options)
    try:
        sb3_env.set_options(options)
    except Exception as exc:  # noqa: BLE001
        assert _named(exc, "options"), f"{options!r}: {exc!r}"
        assert sb3_env._options == before
        return
    accepted()
    rows = copy.deepcopy(sb3_env._options)
    sb3_env.seed(7)
    obs = sb3_env.reset()
    for i, row in enumerate(rows):
        single = StationKeepingEnv()
        o, _ = single.reset(seed=7 + i, options=row or None)
        np.testing.assert_array_equal(obs[i], o)


def _sb3(n=2):
    from airship_gym.envs.sb3 import make_sb3_vec_env

    return make_sb3_vec_env(n, seed=0)


@pytest.mark.parametrize("call, exc, match", [
    (lambda: StationKeepingEnv(dt=5e-324), ValueError, r"dt must be .* in \[1e-06, 5000\]"),
    (lambda: StationKeepingVectorEnv(2, dt=1e-7), ValueError, r"dt must be .* in \[1e-06"),
    (lambda: gym.make(ROBUST_ENV_ID, dt=5e-324), ValueError, r"dt must be .* in \[1e-06"),
    (lambda: StationKeepingVectorEnv(10**9), ValueError, r"num_envs must be .* \[1, 1e\+06\]"),
    (lambda: _sb3().seed("abc"), TypeError, r"seed must be an integer >= 0, got 'abc'"),
    (lambda: _sb3().seed(-1), ValueError, r"seed must be an integer >= 0, got -1"),
    (lambda: _sb3().get_attr("state", indices=[5]), ValueError,
     r"indices must be in \[-2, 2\) \(there are 2 sub-environments\), got 5"),
    (lambda: _sb3().get_attr("dt", indices=2), ValueError, r"indices must be in \[-2, 2\)"),
    (lambda: _sb3().get_attr("state", indices="0"), TypeError,
     r"indices must be None, an int or a sequence of ints in \[-2, 2\), got '0'"),
    (lambda: _sb3().get_attr("state", indices=[0.0]), TypeError, r"indices must be None"),
    (lambda: _sb3().env_is_wrapped(object, indices=[True]), TypeError, r"indices must be None"),
    (lambda: _sb3().set_options({"reset_mask": np.array([True, False])}), ValueError,
     r"options\['reset_mask'\] is not an option here: SB3 resets every airship at once"),
    (lambda: _sb3().set_options([None, {"reset_mask": [True, True]}]), ValueError,
     r"options\[1\]\['reset_mask'\] is not an option here"),
    (lambda: ENV.step([10**400] + [0] * 6), ValueError,
     r"action must hold real numbers within the float range .* 401 digits at index \[0\]"),
])
def test_the_fuzz_findings_are_refused_at_their_source(call, exc, match):
    """The cases a fuzz of about 7,000 bad inputs found unclear: each refused with the
    argument's name and what is allowed."""
    with pytest.raises(exc, match=match):
        call()


def test_an_action_of_huge_integers_is_read_as_floats_and_clipped():
    """Python integers beyond int64 (an object array) are real numbers: the step flies them as
    floats, clipped to +/-1 like any action; the same as the action of ones."""
    a, b = StationKeepingEnv(), StationKeepingEnv()
    a.reset(seed=4)
    b.reset(seed=4)
    for huge in ([10**30] * 7, np.array([10**30, -(10**25), 10**20, 1, 0, 2, -3], dtype=object)):
        want = np.clip(np.array(huge, dtype=np.float64), -1.0, 1.0)
        oa, ra, *_ = a.step(huge)
        ob, rb, *_ = b.step(want)
        np.testing.assert_array_equal(oa, ob)
        assert ra == rb
    v = StationKeepingVectorEnv(2)
    v.reset(seed=0)
    obs, *_ = v.step([[10**30] * 7] * 2)
    assert np.isfinite(obs).all()


# ---------------------------------------------------------------------------- load_policy
PRETRAINED = {"nominal": ROOT / "agents" / "pretrained" / "ppo_station_keeping",
              "robust": ROOT / "agents" / "pretrained" / "ppo_robust"}
#: Each part good half of the time (the shipped nominal or robust one), else broken.
PARTS = {"model.zip": mix(st.sampled_from(["nominal", "robust"]),
                          st.sampled_from(["missing", "junk", "cut", "empty"])),
         "vecnormalize.pkl": mix(st.sampled_from(["nominal", "robust"]),
                                 st.sampled_from(["missing", "junk", "cut"])),
         "config.yml": mix(st.sampled_from(["same", "missing"]),
                           st.sampled_from(["not yaml", "bad env_kwargs"]))}
ENVS = {"none": None, "v0": StationKeepingEnv(), "v1": StationKeepingEnv(integrator=True)}
POLICY_FUZZ = settings(FUZZ, max_examples=24)


def _write_part(folder: Path, name: str, kind: str, source: str, cut: int) -> None:
    path = folder / name
    if kind == "missing":
        return
    if name == "config.yml":
        text = {"same": (PRETRAINED[source] / name).read_text(), "not yaml": "a: [1, 2\n",
                "bad env_kwargs": "hyperparams:\n  env_kwargs: [1, 2]\n"}[kind]
        path.write_text(text)
        return
    if kind in PRETRAINED:
        path.write_bytes((PRETRAINED[kind] / name).read_bytes())
    elif kind == "junk":
        path.write_bytes(bytes(range(256)) * 3)
    elif kind == "cut":  # the source's own file, cut short
        data = (PRETRAINED[source] / name).read_bytes()
        path.write_bytes(data[:cut % len(data)])
    else:
        path.write_bytes(b"")


@POLICY_FUZZ
@given(model=PARTS["model.zip"], stats=PARTS["vecnormalize.pkl"], config=PARTS["config.yml"],
       source=st.sampled_from(sorted(PRETRAINED)), env=st.sampled_from(sorted(ENVS)),
       cut=st.integers(0, 10**6))
def test_a_policy_folder_loads_whole_or_names_its_bad_part(tmp_path_factory, model, stats,
                                                           config, source, env, cut):
    """A run folder of any mix of parts (the shipped nominal and robust ones, missing, junk,
    cut short, empty), loaded with or without an env to fit: it loads exactly when model and
    normalizer are one run's, the config reads, and the env observes what the policy needs
    (a ``v0`` policy flies in a ``v1`` env, not the reverse); else ``FileNotFoundError`` or
    ``ValueError`` naming the part or the folder."""
    from agents.controllers.registry import load_policy

    folder = tmp_path_factory.mktemp("policy")
    for name, kind in (("model.zip", model), ("vecnormalize.pkl", stats), ("config.yml", config)):
        _write_part(folder, name, kind, source, cut)
    loads = (model in PRETRAINED and stats == model and config in ("same", "missing")
             and (env != "v0" or model == "nominal"))
    if loads:
        pol = load_policy(str(folder), env=ENVS[env])
        assert pol.obs_dim == (21 if model == "nominal" else 24)
        obs, _ = (ENVS[env] or ENVS["v1"]).reset(seed=0)
        a = pol.act(obs)
        assert a.shape == (7,) and np.all(np.abs(a) <= 1.0)
        accepted()
        return
    with pytest.raises((FileNotFoundError, ValueError)) as info:
        load_policy(str(folder), env=ENVS[env])
    msg = str(info.value)
    assert any(part in msg for part in ("model.zip", "vecnormalize.pkl", "config.yml",
                                        str(folder), "observations")), msg
    event("refused")


@FUZZ
@given(spec=st.one_of(st.text(max_size=12), junk,
                      st.sampled_from(["", ".", "/", "lqr ", "LQR", "robust/", "nominal.zip",
                                       "pretrained ", "trim_hold", "ckpt_1.zip"])))
def test_a_policy_spec_is_a_known_name_or_a_loadable_path_else_refused_naming_it(spec):
    from agents.controllers.registry import load_policy

    known = ("lqr", "lqi", "trim-hold", "trim_hold", "pretrained", "robust", "nominal")
    if isinstance(spec, str) and spec in known:
        assert load_policy(spec).act(np.zeros(24 if spec in known[4:6] else 21)).shape == (7,)
        accepted()
        return
    if isinstance(spec, str) and Path(spec).exists():
        return  # a real path of the working folder: its own test above
    with pytest.raises((TypeError, ValueError, FileNotFoundError)) as info:
        load_policy(spec)
    assert isinstance(info.value, TypeError) or repr(str(spec)) in str(info.value) \
        or str(spec) in str(info.value), str(info.value)
    event("refused")


# ---------------------------------------------------------------------------- sweep file
from agents.experiments.sweep import SWEEP_KEYS  # noqa: E402

SWEEP = {"set": {"n_envs": 4, "n_steps": 64, "batch_size": 128, "n_epochs": 1},
         "space": {"smoothness_coef": {"grid": [1.0]}}, "seeds": [1], "timesteps": 2048,
         "checkpoint_every": 512, "eval_every": 1024, "evaluation": {"suite": "smoke"},
         "closed_loop": {"wind_max": 1.0, "step": 1.0, "settle": 20.0}, "name": "fuzz"}
#: What YAML can hold: numbers, strings, booleans, null, lists and mappings.
yaml_junk = st.recursive(
    st.one_of(st.none(), st.booleans(), st.integers(-10**20, 10**20), st.text(max_size=4),
              st.floats(allow_nan=True, allow_infinity=True)),
    lambda inner: st.one_of(st.lists(inner, max_size=3),
                            st.dictionaries(st.text(max_size=4), inner, max_size=2)),
    max_leaves=4)
sweep_value = mix(yaml_junk, st.sampled_from([
    0, 1, 2, 2048, "2e3", 0.5, -1, None, True, [], [1, 2], [1, 1], {}, "asha", "optuna",
    {"name": "asha"}, {"cpu": 1}, {"cpu": 0}, {"suite": "small"}, {"suite": "huge"}, "max",
    {"smoothness_coef": {"grid": []}}, {"gamma": {"uniform": [0.9, 0.99]}},
    {"env_kwargs.wind_max": {"choice": [3.0, 99.0]}}, {"wind_max": 2.0, "step": 1.0},
    "twr5_after30", "final_twr5_after30", "smoke", "airship_gym/StationKeeping-v1", "x/y"]))


@FUZZ
@given(changes=st.dictionaries(st.sampled_from([*SWEEP_KEYS, "epochs", "seed"]), sweep_value,
                               min_size=1, max_size=2))
def test_a_sweep_file_is_read_whole_or_refused_naming_its_key(changes):
    """Any values of any keys of a sweep file (and unknown keys): ``load_sweep`` reads it (and
    the spec holds the values as given) or raises ``ValueError`` naming a key it was given,
    before any trial or Ray."""
    from agents.experiments.sweep import load_sweep

    data = {**SWEEP, **changes}
    try:
        spec = load_sweep(data)
    except ValueError as exc:
        msg = str(exc)
        assert msg.startswith("sweep") or "base:" in msg or "n_envs" in msg, msg
        assert any(k in msg for k in changes) or "base" in msg, (changes, msg)
        event("refused")
        return
    except TypeError as exc:  # only for a value of the wrong type, naming its key
        assert any(k in str(exc) for k in changes), (changes, str(exc))
        event("refused")
        return
    accepted()
    assert spec.seeds == data["seeds"] and set(spec.space) == set(data["space"])


@FUZZ
@given(text=st.one_of(st.text(max_size=40), st.sampled_from([
    "", "- a\n- b\n", "space: [1\n", "seeds: [1]\n", "\x00", "space: {x: {grid: [1]}}\n"])))
def test_a_sweep_file_that_is_no_mapping_is_refused_naming_the_file(tmp_path_factory, text):
    from agents.experiments.sweep import load_sweep

    path = tmp_path_factory.mktemp("sweep") / "s.yml"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    with pytest.raises(ValueError, match=r"^sweep file"):
        load_sweep(path)
    event("refused")
