"""Property-based fuzz of the public entry points (hypothesis, fixed seed, bounded time).

Each test draws inputs, good and bad, and holds the entry point to its contract: a bad input
raises ``ValueError`` or ``TypeError`` naming the argument; an accepted input gives finite
results (or a flagged divergence). Where the contract has a documented boundary (the wind
envelope, the start limits, the longest step) the test computes it independently and checks
that the input is accepted exactly when it lies inside.
"""

from __future__ import annotations

import importlib.util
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
def _script(name: str):
    spec = importlib.util.spec_from_file_location(f"fuzz_{name}", ROOT / "scripts" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


CLOSED_LOOP = _script("closed_loop")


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
