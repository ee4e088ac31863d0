"""Every public entry point validates its input: the error names the argument, its value and
what is allowed; strict booleans, real dtypes only, the envelope at reset, whole policies,
script arguments checked before the work starts."""

from __future__ import annotations

import math
import pickle
import re
import shutil
import time
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import airship_gym  # noqa: F401  (registers the ids)
from airship_gym import AirshipParams
from airship_gym.dynamics import AirshipModel
from airship_gym.dynamics.layout import I_STRIP, pack
from airship_gym.envs import StationKeepingEnv
from airship_gym.envs.sampling import (
    Envelope,
    check_options,
    holdable_vertical_wind_bound,
    holdable_wind_bound,
)
from airship_gym.envs.vector import StationKeepingVectorEnv
from airship_gym.simulation.simulator import MAX_SUBSTEPS, Simulator, substeps_for
from airship_gym.util.validation import (
    InputTypeError,
    check_array,
    check_bool,
    check_output_dir,
    check_real,
)
from tests.helpers import load_script

ROOT = Path(__file__).resolve().parent.parent
P0 = AirshipParams.as800()
PRETRAINED = ROOT / "agents" / "pretrained" / "ppo_station_keeping"


def at(**kw) -> np.ndarray:
    """A state (12,) from named entries, zeros elsewhere."""
    names = ("N", "E", "D", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")
    return np.array([float(kw.get(n, 0.0)) for n in names])


# ---------------------------------------------------------------------------- the helpers
@pytest.mark.parametrize("value", ["False", "no", [False], 0, 1, None, 0.0, np.int64(1)])
def test_booleans_are_true_or_false_only(value):
    with pytest.raises(TypeError, match="flag must be True or False, got ") as info:
        check_bool(value, "flag")
    assert isinstance(info.value, ValueError)  # callers catching ValueError keep working
    assert check_bool(np.True_, "flag") is True and check_bool(False, "flag") is False


@pytest.mark.parametrize("value", ["0.1", True, 1j, np.complex128(0.5), None, [0.1], b"1"])
def test_numbers_are_real_not_converted(value):
    with pytest.raises(InputTypeError, match="dt must be a finite real number > 0, got"):
        check_real(value, "dt", low=0.0, low_open=True)


def test_number_ranges_are_stated_in_the_message():
    assert check_real(np.float32(0.25), "p", low=0.0, high=1.0) == 0.25
    with pytest.raises(ValueError, match=r"p must be a finite real number in \[0, 1\], got 1.5"):
        check_real(1.5, "p", low=0.0, high=1.0)
    with pytest.raises(ValueError, match="got nan"):
        check_real(math.nan, "p")
    with pytest.raises(ValueError, match="x must be a finite real number, got 1000"):
        check_real(10**400, "x")


@pytest.mark.parametrize("low_open, high_open", [(False, False), (True, False), (False, True),
                                                 (True, True)])
def test_each_end_of_a_range_is_open_or_closed_as_asked(low_open, high_open):
    """At exactly 0 and 90 (the env's max_angle_deg is (0, 90)): a closed end accepts its
    bound, an open one refuses it; just inside is always accepted."""
    kw = {"low": 0.0, "high": 90.0, "low_open": low_open, "high_open": high_open}
    for bound, is_open in ((0.0, low_open), (90.0, high_open)):
        if is_open:
            with pytest.raises(ValueError, match=f"got {bound:g}"):
                check_real(bound, "a", **kw)
        else:
            assert check_real(bound, "a", **kw) == bound
    assert check_real(1e-9, "a", **kw) == 1e-9 and check_real(90.0 - 1e-9, "a", **kw) < 90.0
    with pytest.raises(ValueError, match=r"max_angle_deg must be .* in \(0, 90\), got 90"):
        StationKeepingEnv(max_angle_deg=90.0)


def test_complex_arrays_are_refused_not_cast():
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no ComplexWarning: nothing is cast
        for value in (np.ones(3, complex), [1j, 0, 0], np.zeros(3, np.complex64)):
            with pytest.raises(TypeError, match="wind must hold real numbers, got complex"):
                check_array(value, "wind", (3,))
    with pytest.raises(TypeError, match="boolean"):
        check_array(np.ones(3, bool), "wind", (3,))
    with pytest.raises(TypeError, match="string"):
        check_array(["a", "b", "c"], "wind", (3,))
    with pytest.raises(ValueError, match=r"wind must have shape \(3,\) or \(N, 3\), got shape"):
        check_array(np.zeros(4), "wind", [(3,), (None, 3)])
    with pytest.raises(ValueError, match=r"wind contains NaN or inf \(at index \[1, 2\]\)"):
        check_array(np.array([[0, 0, 0], [0, 0, np.inf]]), "wind", [(None, 3)])
    a = check_array(np.arange(3, dtype=np.int32), "wind", (3,))
    assert a.dtype == np.float64 and a.flags.c_contiguous


def test_output_folder_is_checked_by_writing_into_it(tmp_path):
    assert check_output_dir(tmp_path / "a" / "b").is_dir()
    assert list((tmp_path / "a" / "b").iterdir()) == []  # the probe file is removed
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(ValueError, match="--out .* is a file, not a folder"):
        check_output_dir(f)
    with pytest.raises(ValueError, match="--out .*: cannot write there"):
        check_output_dir(f / "sub")  # a parent that is a file: refused even for root


# ---------------------------------------------------------------------------- the envelope
def test_vertical_wind_bound_is_vectored_thrust_against_the_models_cross_flow_drag():
    # 2 T_max = 1/2 rho (eta C_dc) (pi L D / 4) w^2 with the AS800's values by hand:
    # 1/2 1.225 0.73 (pi 9 2.25 / 4) = 7.11122 kg/m, so w = sqrt(50 / 7.11122) = 2.65163 m/s
    q = 0.5 * 1.225 * 0.73 * math.pi * 9.0 * 2.25 / 4.0
    assert q == pytest.approx(7.11122, abs=1e-5)
    assert holdable_vertical_wind_bound(P0) == pytest.approx(math.sqrt(50.0 / q), rel=1e-12)
    assert holdable_vertical_wind_bound(P0) == pytest.approx(2.65163, abs=1e-5)
    # the drag coefficient is the model's own strip integral (8 Gauss-Legendre stations)
    P = pack(P0)
    assert P[I_STRIP + 1:I_STRIP + 2 * P0.n_strips:2].sum() == pytest.approx(q, rel=1e-3)
    # without vectoring beyond 30 deg the thrust is half: the bound falls by sqrt(2)
    p30 = P0.replace(vectoring_max=math.radians(30), vectoring_min=math.radians(-30))
    assert holdable_vertical_wind_bound(p30) == pytest.approx(2.65163 / math.sqrt(2), abs=1e-5)
    # the reach is the larger of the two sides, each capped at 90 deg: vectoring over
    # [-30, 90] deg reaches the vertical upwards (the full bound); over [-60, 30] deg it
    # reaches 60 deg downwards, sin 60 deg of the thrust; over [-120, 45] the cap holds
    up = P0.replace(vectoring_min=math.radians(-30))
    assert holdable_vertical_wind_bound(up) == pytest.approx(2.65163, abs=1e-5)
    down = P0.replace(vectoring_max=math.radians(30), vectoring_min=math.radians(-60))
    assert holdable_vertical_wind_bound(down) == pytest.approx(
        2.65163 * math.sqrt(math.sin(math.radians(60))), abs=1e-5)
    wide = P0.replace(vectoring_max=math.radians(45), vectoring_min=math.radians(-120))
    assert holdable_vertical_wind_bound(wide) == pytest.approx(2.65163, abs=1e-5)
    e = Envelope.of(P0)
    assert e.wind_horizontal == pytest.approx(0.9 * holdable_wind_bound(P0), rel=1e-12)
    assert e.wind_vertical == pytest.approx(0.9 * 2.65163, abs=1e-5)


@pytest.mark.parametrize("wind, ok", [
    ([13.28, 0.0, 0.0], True), ([13.30, 0.0, 0.0], False),   # 0.9 x 14.766 = 13.289 m/s
    ([9.39, 9.39, 0.0], True), ([9.40, 9.40, 0.0], False),   # the same speed diagonally
    ([0.0, 0.0, 2.38], True), ([0.0, 0.0, -2.39], False),    # 0.9 x 2.6516 = 2.386 m/s
    ([0.0, 0.0, 400.0], False), ([100.0, 0.0, 0.0], False),
])
def test_a_reset_wind_outside_the_envelope_is_refused(wind, ok):
    env = StationKeepingEnv()
    if ok:
        _, info = env.reset(seed=0, options={"wind_ned": wind})
        assert np.array_equal(info["wind_ned"], wind)
    else:
        with pytest.raises(ValueError, match=r"options\['wind_ned'\] = .* above the holdable"):
            env.reset(seed=0, options={"wind_ned": wind})


def test_a_weaker_airship_given_at_reset_has_its_own_envelope():
    weak = P0.replace(thrust_max=10.0)  # bound sqrt(10 / 25) = 0.632 of the AS800's: 8.40 m/s
    env = StationKeepingEnv()
    env.reset(seed=0, options={"params": weak, "wind_ned": [8.3, 0, 0]})
    with pytest.raises(ValueError, match=r"8\.4 m/s"):
        env.reset(seed=0, options={"params": weak, "wind_ned": [8.5, 0, 0]})


@pytest.mark.parametrize("state, ok, match", [
    (at(N=99.9), True, ""), (at(N=100.0), False, "max_distance"),
    (at(D=60.0, E=80.0), False, "100 m from the station"),
    (at(phi=math.radians(59.9)), True, ""), (at(theta=math.radians(-60.0)), False, "pitch"),
    (at(u=60.0, v=80.0), True, ""), (at(u=60.0, v=80.1), False, "100 m/s"),
    (at(p=12.0, q=16.0), True, ""), (at(r=20.1), False, "20 rad/s"),
])
def test_a_start_that_is_terminal_or_too_fast_is_refused(state, ok, match):
    env = StationKeepingEnv()
    opts = {"initial_state": state, "wind_ned": [0.0, 0.0, 0.0]}
    if ok:
        env.reset(seed=0, options=opts)
        assert np.array_equal(env.state, state)
    else:
        with pytest.raises(ValueError, match=match):
            env.reset(seed=0, options=opts)


def test_the_airspeed_of_a_start_is_checked_in_its_wind():
    env = StationKeepingEnv()
    x = at(u=95.0)  # 95 m/s forward into a 10 m/s headwind: 105 m/s airspeed
    with pytest.raises(ValueError, match="airspeed of 105 m/s"):
        env.reset(seed=0, options={"initial_state": x, "wind_ned": [-10.0, 0, 0]})
    env.reset(seed=0, options={"initial_state": x, "wind_ned": [10.0, 0, 0]})  # 85 m/s


@pytest.mark.parametrize("kwargs, match", [
    ({"wind_vertical_max": 2.4}, "wind_vertical_max = 2.4 m/s is above the holdable vertical"),
    ({"wind_vertical_max": 1000.0}, "wind_vertical_max"),
    ({"offset_vertical": 1000.0}, "offset_vertical = 1000.0 m reach"),
    ({"offset_horizontal": 99.96}, "max_distance"),        # hypot(99.96, 3) = 100.005 m
    ({"offset_horizontal": 30.0, "max_distance": 25.0}, "max_distance"),
    ({"turbulence": 3.1, "wind_max": 13.0}, "a third of the holdable wind"),
    ({"turbulence": {"sigma": 1000.0}}, "turbulence"),
    ({"gusts": {"amplitude": 14.0, "rise_time": 2.0, "direction_ned": (1, 0, 0)}},
     "gusts \\(peak\\)"),
    ({"gusts": {"amplitude": 3.0, "rise_time": 2.0, "direction_ned": (0, 0, 1)}}, "vertical"),
    ({"gusts": {"random": {"amplitude": (0.0, 1000.0)}}}, "largest amplitude"),
])
def test_a_configuration_beyond_the_envelope_is_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        StationKeepingEnv(**kwargs)


def test_configurations_at_the_edge_of_the_envelope_are_accepted():
    # hypot(99, 3) = 99.05 m < 100 m; 2.38 m/s < 2.386 m/s; a turbulence scale of 2.9 gives
    # sigma = 2.9 x 1.448 = 4.2 m/s at 13 m/s, below 13.289 / 3 = 4.43 m/s
    env = StationKeepingEnv(offset_horizontal=99.0, wind_vertical_max=2.38, wind_max=13.0,
                            turbulence=2.9)
    _, info = env.reset(seed=0)
    assert info["distance"] < 100.0


@pytest.mark.parametrize("name", ["randomize", "command_delay", "integrator"])
@pytest.mark.parametrize("value", ["False", "no", [False], 0, 1, None])
def test_env_flags_are_strict_booleans(name, value):
    with pytest.raises(TypeError, match=re.escape(f"{name} must be True or False, got "
                                                  f"{value!r} ({type(value).__name__})")):
        StationKeepingEnv(**{name: value})


@pytest.mark.parametrize("kwargs, exc, match", [
    ({"dt": "0.1"}, TypeError, r"dt must be a finite real number in \[1e-06, 5000\], got '0.1'"),
    ({"dt": True}, TypeError, r"dt must be a finite real number in \[1e-06, 5000\], got True"),
    ({"dt": 1e7}, ValueError,
     r"dt must be a finite real number in \[1e-06, 5000\], got 10000000.0"),
    ({"radius": 0.5 + 0j}, TypeError, r"radius must be a finite real number > 0, got \(0.5\+0j\)"),
    ({"max_angle_deg": b"1"}, TypeError,
     r"max_angle_deg must be a finite real number in \(0, 90\), got b'1' \(bytes\)"),
    ({"wind_max": True}, TypeError, r"wind_max must be a finite real number .*, got True"),
    ({"drift_probability": "0.5"}, TypeError, r"drift_probability must be .* in \[0, 1\]"),
    ({"formulation": ["paper"]}, TypeError,
     r"formulation must be one of \['kirchhoff', 'paper'\], got \['paper'\] \(list\)"),
    ({"params": "as800"}, TypeError, "params must be an AirshipParams"),
    ({"heaviness_range": (0.0, 0.1)}, ValueError, "heaviness_range .* needs randomize=True"),
    ({"randomize": True, "a_z_range": (-2.0, 0.0)}, ValueError,
     r"a_z_range: ranges\['a_z'\] = \(-2.0, 0.0\) makes the airship invalid at -2.0: Mbar_a "
     r"is not positive definite"),
    ({"randomize": True, "heaviness_range": (-2.0, 0.0)}, ValueError,
     r"heaviness_range\[0\] must be a finite real number > -1"),
    ({"randomize": True, "parameter_ranges": "J_x"}, TypeError,
     r"parameter_ranges must be a dict or None, got 'J_x' \(str\)"),
    ({"randomize": True, "parameter_ranges": {"J_x": (1j, 2.0)}}, TypeError,
     r"parameter_ranges\['J_x'\]\[0\]"),
    ({"actuators": {"fin_rate": 0.0}}, ValueError,
     r"actuators: ActuatorModel.fin_rate must be > 0 .*, got 0.0"),
    ({"sensor_noise": -1.0}, ValueError,
     r"sensor_noise: SensorModel.scale must be >= 0 .*, got -1.0"),
    ({"reward_weights": {"position": True}}, ValueError,
     "reward_weights: RewardWeights.position must be a number, got True"),
])
def test_env_arguments_are_validated_naming_them(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        StationKeepingEnv(**kwargs)


@pytest.mark.parametrize("seed", ["abcde", -1, 1.5, True, [1, 2], "0"])
def test_a_bad_seed_is_refused_naming_it(seed):
    env = StationKeepingEnv()
    with pytest.raises((TypeError, ValueError), match=r"seed must be an integer >= 0, got"):
        env.reset(seed=seed)


@pytest.mark.parametrize("options, exc, match", [
    ("wind", TypeError, "options must be a dict"),
    ({"foo": "bar"}, ValueError, r"unknown reset options \['foo'\]"),
    ({"wind_ned": [1j, 0, 0]}, TypeError, r"options\['wind_ned'\] must hold real numbers"),
    ({"initial_state": np.zeros(12, complex)}, TypeError, "initial_state.*complex"),
    ({"params": {"J_x": 3.0}}, TypeError, "params.*must be an AirshipParams"),
    ({"gusts": 5}, TypeError, r"options\['gusts'\]: gusts must be None"),
    ({"turbulence": {"sigma": 100.0}}, ValueError, r"options\['turbulence'\] has an intensity"),
])
def test_bad_reset_options_raise_naming_them(options, exc, match):
    with pytest.raises(exc, match=match):
        StationKeepingEnv().reset(seed=0, options=options)


def test_an_env_turbulence_is_checked_in_a_reset_wind_above_wind_max():
    env = StationKeepingEnv(wind_max=5.0, turbulence=3.0)  # 3 x 0.557 = 1.67 m/s at 5 m/s
    env.reset(seed=0, options={"wind_ned": [5.0, 0, 0]})
    with pytest.raises(ValueError, match="the env's turbulence"):  # 3 x 1.48 = 4.44 m/s
        env.reset(seed=0, options={"wind_ned": [13.28, 0, 0]})


@pytest.mark.parametrize("action, exc, match", [
    (np.full(7, 0.5j), TypeError, "action must hold real numbers, got complex"),
    (np.ones(7, complex), TypeError, "complex"), (np.ones(7, bool), TypeError, "boolean"),
    ([0.0] * 6 + ["x"], TypeError, "string"), (np.zeros(6), ValueError, r"shape \(7,\)"),
    (np.full(7, np.nan), ValueError, "NaN or inf"),
])
def test_actions_must_be_seven_real_numbers(action, exc, match):
    env = StationKeepingEnv()
    env.reset(seed=0)
    before = env.state
    with pytest.raises(exc, match=match):
        env.step(action)
    assert np.array_equal(env.state, before)
    env.step([0.1] * 7)  # a list of floats is an action


# ---------------------------------------------------------------------------- vector env
def _snapshot(venv):
    return venv._E.copy(), [r.bit_generator.state for r in venv.np_random]


@pytest.mark.parametrize("options, match", [
    ({"wind_ned": np.array([[0, 0, 0]] * 2 + [[0, 0, np.nan]] + [[0, 0, 0]])},
     r"options\['wind_ned'\]\[2\] \(sub-environment 2\) contains NaN"),
    ({"wind_ned": np.array([[1.0, 0, 0]] * 3 + [[0, 0, 400.0]])},
     r"\[3\] \(sub-environment 3\) = \[0, 0, 400\] m/s"),
    ({"initial_state": np.array([at()] * 3 + [at(N=500.0)])}, r"\[3\].*max_distance"),
    ({"params": [P0, P0, {"J_x": 3.0}, P0]}, r"options\['params'\]\[2\]"),
    ({"turbulence": [None, None, None, -1.0]}, r"options\['turbulence'\]\[3\]"),
    ({"wind_ned": np.zeros((4, 3), complex)}, "complex"),
    ({"wind_ned": np.zeros((5, 3))}, r"shape \(3,\) or \(4, 3\)"),
    ({"foo": "bar"}, r"unknown reset options \['foo'\]"),
])
def test_vector_reset_validates_every_row_before_touching_any(options, match):
    venv = StationKeepingVectorEnv(4)
    venv.reset(seed=0)
    venv.step(np.zeros((4, 7)))
    before, rngs = _snapshot(venv)
    with pytest.raises((TypeError, ValueError), match=match):
        venv.reset(seed=7, options=options)
    after, rngs_after = _snapshot(venv)
    assert np.array_equal(before, after) and rngs == rngs_after  # nothing reset, nothing drawn


@pytest.mark.parametrize("seed, match", [("abc", "seed must be None, an int"),
                                         ([1, 2, 3], "one seed per sub-environment"),
                                         ([0, 1, 2.5, 3], r"seed\[2\] must be an integer"),
                                         (-1, "seed must be an integer >= 0")])
def test_vector_seeds_are_validated(seed, match):
    venv = StationKeepingVectorEnv(4)
    with pytest.raises((TypeError, ValueError), match=match):
        venv.reset(seed=seed)


@pytest.mark.parametrize("actions, exc", [(np.zeros((3, 7), complex), TypeError),
                                          (np.ones((3, 7), bool), TypeError),
                                          (np.zeros((3, 6)), ValueError)])
def test_vector_actions_are_refused_before_any_airship_moves(actions, exc):
    venv = StationKeepingVectorEnv(3)
    venv.reset(seed=0)
    before = venv.states
    with pytest.raises(exc, match="actions"):
        venv.step(actions)
    assert np.array_equal(venv.states, before)


@pytest.mark.parametrize("kwargs, match", [({"render_envs": -1}, "render_envs"),
                                           ({"render_envs": "1"}, "render_envs"),
                                           ({"num_envs": 2.0}, "num_envs must be an integer"),
                                           ({"num_threads": True}, "num_threads")])
def test_vector_constructor_arguments_are_integers(kwargs, match):
    with pytest.raises((TypeError, ValueError), match=match):
        StationKeepingVectorEnv(**{"num_envs": 2, **kwargs})


def test_check_options_names_the_row():
    env = StationKeepingEnv()
    with pytest.raises(ValueError, match=r"options\['wind_ned'\]\[5\] \(sub-environment 5\)"):
        check_options({"wind_ned": [50.0, 0, 0]}, env.config, env.envelope, row=5)



# ---------------------------------------------------------------------------- SB3 adapter
@pytest.mark.parametrize("options, exc, match", [
    ([{}], ValueError, r"one mapping per sub-environment \(3\), got 1"),
    ([{}, {}, {}, {}], ValueError, r"one mapping per sub-environment \(3\), got 4"),
    ("wind", TypeError, "options must be None, a mapping, or a list of 3 mappings"),
    ([{}, 3, {}], TypeError, r"options\[1\] must be a mapping or None, got 3"),
    ([{}, {}, {"wind_ned": [0, 0, 400]}], ValueError,
     r"options\['wind_ned'\]\[2\] \(sub-environment 2\)"),
    ({"foo": "bar"}, ValueError, r"unknown reset options \['foo'\]"),
])
def test_sb3_set_options_names_the_argument_and_what_is_allowed(options, exc, match):
    pytest.importorskip("stable_baselines3")
    from airship_gym.envs.sb3 import make_sb3_vec_env

    venv = make_sb3_vec_env(num_envs=3, seed=0)
    # one row's options, the others None: only that row takes them
    venv.set_options([None, {"wind_ned": [1.0, -2.0, 0.5]}, None])
    with pytest.raises(exc, match=match):
        venv.set_options(options)
    venv.reset()  # the refused call left the options before it in place
    assert venv.reset_infos[1]["wind_ned"].tolist() == [1.0, -2.0, 0.5]
    assert venv.reset_infos[0]["wind_ned"].tolist() != [1.0, -2.0, 0.5]


@pytest.mark.parametrize("args", [(), (3,), ("dt", "radius")])
def test_sb3_get_wrapper_attr_needs_one_attribute_name(args):
    pytest.importorskip("stable_baselines3")
    from airship_gym.envs.sb3 import make_sb3_vec_env

    venv = make_sb3_vec_env(num_envs=2)
    with pytest.raises(TypeError, match=r"env_method\('get_wrapper_attr', name\) takes one"):
        venv.env_method("get_wrapper_attr", *args)
    assert venv.env_method("get_wrapper_attr", "dt") == [0.1, 0.1]


# ---------------------------------------------------------------------------- hyperparameters
@pytest.mark.parametrize("overrides, match", [
    ({"clip_range": -0.2}, "clip_range must be a finite number > 0 or 'lin_<number > 0>', "
                           "got -0.2"),
    ({"clip_range": 0}, "clip_range must be a finite number > 0"),
    ({"clip_range": math.nan}, "clip_range must be a finite number > 0"),
    ({"clip_range": "lin_-0.2"}, "clip_range must be a finite number > 0 .*got 'lin_-0.2'"),
    ({"clip_range": "lin_nan"}, "clip_range must be"),
    ({"clip_range": "lin_0"}, "clip_range must be"),
    ({"learning_rate": "lin_inf"}, "learning_rate must be a finite number > 0"),
    ({"learning_rate": -3e-4}, "learning_rate must be"),
    ({"clip_range_vf": -1.0}, "clip_range_vf must be"),
    ({"normalize": {"clip_obs": -1}}, r"normalize.clip_obs must be a finite number > 0, got -1"),
    ({"normalize": {"clip_obs": 0.0}}, "normalize.clip_obs"),
    ({"normalize": {"clip_obs": math.inf}}, "normalize.clip_obs"),
    ({"normalize": {"clip_obs": "10"}}, "normalize.clip_obs"),
    ({"normalize": {"clip_reward": -1.0}}, "normalize.clip_reward must be a finite number > 0"),
    ({"normalize": {"clip_reward": math.nan}}, "normalize.clip_reward"),
    ({"normalize": {"epsilon": 0}}, "normalize.epsilon"),
    ({"normalize": {"norm_obs": "yes"}}, "normalize.norm_obs must be true or false"),
    ({"normalize": {"clip_ob": 5.0}}, r"unknown keys \['clip_ob'\] in hyperparameter normalize"),
])
def test_bad_ppo_and_normalizer_hyperparameters_are_refused_naming_the_key(overrides, match):
    from agents.training.hyperparams import load_hyperparams

    with pytest.raises(ValueError, match=match):
        load_hyperparams(overrides=overrides)


def test_good_schedules_and_clips_are_accepted():
    from agents.training.hyperparams import load_hyperparams, ppo_kwargs

    hp = load_hyperparams(overrides={"clip_range": "lin_0.2", "clip_range_vf": None,
                                     "normalize": {"clip_obs": 5.0, "clip_reward": 2}})
    kw = ppo_kwargs(hp)
    assert kw["clip_range"](0.5) == pytest.approx(0.1) and kw["learning_rate"](1.0) == 3e-4
    assert hp["normalize"] == {"norm_obs": True, "norm_reward": True, "clip_obs": 5.0,
                               "clip_reward": 2}


def test_hyperparameters_without_gamma_or_gae_lambda_take_sb3_s_defaults():
    """A file that leaves out ``gamma`` and ``gae_lambda`` is valid (PPO's own defaults,
    0.99 and 0.95, apply); given, each must lie in (0, 1], 1 included."""
    from agents.training.hyperparams import load_hyperparams, ppo_kwargs, validate

    hp = load_hyperparams()
    for key in ("gamma", "gae_lambda"):
        hp.pop(key)
    validate(hp)
    kw = ppo_kwargs(hp)
    assert "gamma" not in kw and "gae_lambda" not in kw
    hp = load_hyperparams(overrides={"gamma": 1.0, "gae_lambda": 1})
    assert (hp["gamma"], hp["gae_lambda"]) == (1.0, 1)
    with pytest.raises(ValueError, match=r"gae_lambda must be a number in \(0, 1\]"):
        load_hyperparams(overrides={"gae_lambda": 0.0})


def test_check_choice_takes_only_an_equal_value_of_a_choice_s_type():
    from airship_gym.util.validation import InputTypeError, check_choice

    assert check_choice("paper", "formulation", ["kirchhoff", "paper"]) == "paper"
    with pytest.raises(ValueError, match=r"mode must be one of \['a', 'b'\], got 'c'"):
        check_choice("c", "mode", ["a", "b"])
    with pytest.raises(InputTypeError, match="mode must be one of"):
        check_choice(1, "mode", ["a", "b"])  # not a string among strings: a type error
    with pytest.raises(ValueError, match="n must be one of"):
        check_choice(3, "n", [1, 2])
    assert check_choice(2, "n", [1, 2]) == 2
    with pytest.raises(ValueError, match="x must be one of"):
        check_choice(np.array([1, 2]), "x", [1])  # an ambiguous comparison is no match


# ---------------------------------------------------------------------------- model, simulator
@pytest.mark.parametrize("arg", [0, 1, 2])
def test_model_refuses_complex_input(arg):
    args = [np.zeros(12), np.zeros(7), np.zeros(3)]
    args[arg] = args[arg].astype(complex) + 1j
    name = ("state", "action", "wind_ned")[arg]
    with pytest.raises(TypeError, match=f"{name} must hold real numbers, got complex"):
        AirshipModel().derivatives(*args)


def test_model_arguments_are_checked():
    with pytest.raises(TypeError, match="formulation must be one of"):
        AirshipModel(formulation=["paper"])
    with pytest.raises(TypeError, match="aerodynamics must be True, False, None or one of"):
        AirshipModel(aerodynamics=1)
    assert AirshipModel(aerodynamics=np.True_).aerodynamics == "full"
    with pytest.raises(TypeError, match="action must hold real numbers"):
        AirshipModel().clip_action(np.ones(7, complex))


def test_simulator_refuses_a_step_it_would_take_minutes_over():
    assert substeps_for(5000.0) == MAX_SUBSTEPS == 100_000
    t = time.perf_counter()
    for dt in (1e7, 1e308):
        with pytest.raises(ValueError, match=r"dt must be at most 5000 s .*got (1e\+308|1000)"):
            Simulator(dt=dt)
        with pytest.raises(ValueError, match="dt must be at most 5000 s"):
            Simulator().step(np.zeros(7), dt=dt)
    assert time.perf_counter() - t < 1.0
    with pytest.raises(TypeError, match="dt must be a finite real number > 0, got '0.1'"):
        Simulator(dt="0.1")
    with pytest.raises(ValueError, match=r"max_substep must be a finite real number in \(0, 1\]"):
        Simulator(max_substep=0.0)
    with pytest.raises(TypeError, match="wind must be None or a wind model"):
        Simulator(wind=(1.0, 0.0, 0.0))
    with pytest.raises(TypeError, match="model must be an AirshipModel"):
        Simulator(model=P0)
    with pytest.raises(ValueError, match="time must be a finite real number, got nan"):
        Simulator().reset(np.zeros(12), time=math.nan)


# ---------------------------------------------------------------------------- parameter files
def _as800_text() -> str:
    return (ROOT / "airship_gym" / "data" / "as800.yaml").read_text()


def _edit(tmp_path, old: str, new: str) -> Path:
    text = _as800_text()
    assert old in text
    p = tmp_path / "edited.yaml"
    p.write_text(text.replace(old, new, 1))
    return p


def test_zero_axial_drag_is_refused_when_loading(tmp_path):
    p = _edit(tmp_path, "{value: 0.045,", "{value: 0,")
    with pytest.raises(ValueError, match=r"edited.yaml: aerodynamics.C_D0 \(AirshipParams.C_D0\)"
                       r" must be > 0"):
        AirshipParams.from_file(p)


def test_a_non_numeric_volume_names_the_entry_not_a_conversion(tmp_path):
    p = _edit(tmp_path, "{value: 24.0,", "{value: abc,")
    with pytest.raises(TypeError, match=r"edited.yaml: geometry.volume must be a finite real "
                       r"number, got 'abc'") as info:
        AirshipParams.from_file(p)
    assert "could not convert" not in str(info.value)


def test_true_in_a_degree_field_is_not_one_degree(tmp_path):
    p = _edit(tmp_path, "stall_angle:  {value: 25.0,", "stall_angle:  {value: true,")
    with pytest.raises(TypeError, match=r"fins.stall_angle \(deg\) must be a finite real number"):
        AirshipParams.from_file(p)
    p = _edit(tmp_path, "[45.0, 135.0, 225.0, 315.0]", "[45.0, true, 225.0, 315.0]")
    with pytest.raises(TypeError, match=r"fins.angles\[1\] \(deg\)"):
        AirshipParams.from_file(p)


def test_a_truncated_file_names_the_file_and_the_line(tmp_path):
    text = _as800_text()
    cut = text.index('note: "hull diameter') + 10
    p = tmp_path / "cut.yaml"
    p.write_text(text[:cut])
    line = text[:cut].count("\n") + 1
    with pytest.raises(ValueError, match=f"cut.yaml: not a valid YAML parameter file .* at line "
                       f"{line}, column .*is it complete"):
        AirshipParams.from_file(p)


def test_an_exponent_without_a_point_is_read_as_the_number(tmp_path):
    # YAML 1.1 (PyYAML) reads 4.5e-2 as a float but 45e-3 as a string
    p = _edit(tmp_path, "{value: 0.045,", "{value: 45e-3,")
    assert AirshipParams.from_file(p).C_D0 == 0.045


@pytest.mark.parametrize("path, exc, match", [(3, TypeError, "path must be a str"),
                                              ("missing.yaml", FileNotFoundError, "missing")])
def test_bad_parameter_paths(path, exc, match, tmp_path):
    with pytest.raises(exc, match=match):
        AirshipParams.from_file(path)
    with pytest.raises(ValueError, match="is a folder, not a parameter file"):
        AirshipParams.from_file(tmp_path)


# ---------------------------------------------------------------------------- policies
def _policy_folder(tmp_path, files=("model.zip", "vecnormalize.pkl", "config.yml")) -> Path:
    d = tmp_path / "policy"
    d.mkdir()
    for f in files:
        shutil.copy(PRETRAINED / f, d / f)
    return d


def test_a_complete_policy_loads_and_acts_like_the_shipped_one(tmp_path):
    from agents.controllers.ppo.policy import PPOPolicy
    from agents.controllers.registry import load_policy

    ref = load_policy("nominal")
    pol = PPOPolicy.load(_policy_folder(tmp_path), env=StationKeepingEnv())
    obs, _ = StationKeepingEnv().reset(seed=3)
    np.testing.assert_array_equal(pol.act(obs), ref.act(obs))
    assert pol.obs_mean.shape == (21,) and pol.env_kwargs == ref.env_kwargs
    pol.check_env(StationKeepingEnv(integrator=True))  # a v0 policy flies in a v1 env


def test_a_normalizer_with_a_constant_entry_loads_and_a_negative_variance_does_not(tmp_path):
    """A zero variance is a legitimate statistic (an entry that never moved: the normalizer's
    epsilon keeps it finite); a negative or non-finite one only comes from a damaged file."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from agents.controllers.ppo.policy import PPOPolicy

    d = _policy_folder(tmp_path, ("model.zip", "config.yml"))
    shipped = VecNormalize.load(str(PRETRAINED / "vecnormalize.pkl"),
                                DummyVecEnv([StationKeepingEnv]))
    obs, _ = StationKeepingEnv().reset(seed=3)
    for var5, ok in ((0.0, True), (-1e-3, False), (np.nan, False), (np.inf, False)):
        shipped.obs_rms.var[5] = var5
        shipped.save(str(d / "vecnormalize.pkl"))
        if ok:
            pol = PPOPolicy.load(d, env=StationKeepingEnv())
            assert pol.obs_var[5] == 0.0 and np.all(np.isfinite(pol.act(obs)))
        else:
            with pytest.raises(ValueError, match="statistics are not finite .or a variance"):
                PPOPolicy.load(d)


def test_a_policy_without_its_normalizer_does_not_load(tmp_path):
    from agents.controllers.ppo.policy import PPOPolicy

    with pytest.raises(FileNotFoundError, match="no vecnormalize.pkl in .*loads whole"):
        PPOPolicy.load(_policy_folder(tmp_path, ("model.zip",)))


def test_a_wrong_object_in_the_normalizer_file_does_not_load(tmp_path):
    from agents.controllers.ppo.policy import PPOPolicy

    d = _policy_folder(tmp_path, ("model.zip",))
    with open(d / "vecnormalize.pkl", "wb") as fh:
        pickle.dump({"mean": np.zeros(21)}, fh)
    with pytest.raises(ValueError, match="vecnormalize.pkl: holds a dict, not the VecNormalize"):
        PPOPolicy.load(d)
    (d / "vecnormalize.pkl").write_bytes((PRETRAINED / "vecnormalize.pkl").read_bytes()[:300])
    with pytest.raises(ValueError, match="vecnormalize.pkl: cannot be read .*truncated"):
        PPOPolicy.load(d)


def test_a_model_of_another_env_does_not_load(tmp_path):
    from stable_baselines3 import PPO

    from agents.controllers.ppo.policy import PPOPolicy

    d = _policy_folder(tmp_path, ("vecnormalize.pkl",))
    PPO("MlpPolicy", "CartPole-v1", n_steps=64, device="cpu").save(d / "model.zip")
    with pytest.raises(ValueError, match=r"model.zip: the model's observation space is Box.*\(4,\)"
                       r".*trained on another env"):
        PPOPolicy.load(d)


@pytest.mark.parametrize("keep", [0.0, 0.5, 0.99])
def test_a_truncated_model_does_not_load(tmp_path, keep):
    from agents.controllers.ppo.policy import PPOPolicy

    d = _policy_folder(tmp_path, ("vecnormalize.pkl",))
    raw = (PRETRAINED / "model.zip").read_bytes()
    (d / "model.zip").write_bytes(raw[:int(keep * len(raw))])
    with pytest.raises(ValueError, match="model.zip: (not a zip file|a damaged)"):
        PPOPolicy.load(d)


def test_a_v1_policy_is_refused_by_a_v0_env(tmp_path):
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from agents.controllers.ppo.policy import PPOPolicy

    d = tmp_path / "v1"
    d.mkdir()
    venv = VecNormalize(DummyVecEnv([lambda: StationKeepingEnv(integrator=True)]))
    PPO("MlpPolicy", venv, n_steps=64, device="cpu").save(d / "model.zip")
    venv.save(str(d / "vecnormalize.pkl"))
    assert PPOPolicy.load(d, env=StationKeepingEnv(integrator=True)).obs_dim == 24
    with pytest.raises(ValueError, match="trained on 24 observations; the env observes 21"):
        PPOPolicy.load(d, env=StationKeepingEnv())
    shutil.copy(PRETRAINED / "vecnormalize.pkl", d / "vecnormalize.pkl")  # v0's statistics
    with pytest.raises(ValueError, match=r"statistics have shape \(21,\); the model observes 24"):
        PPOPolicy.load(d)


@pytest.mark.parametrize("spec, kw, exc, match", [
    (123, {}, TypeError, "policy spec must be a string or a path"),
    ("nothing", {}, ValueError, "unknown policy 'nothing'"),
    ("lqr", {"wind_max": math.nan}, ValueError, "wind_max must be a finite real number in"),
    ("lqr", {"wind_max": 100.0}, ValueError, r"wind_max .* in \[0, 13.2892\]"),
])
def test_load_policy_arguments(spec, kw, exc, match):
    from agents.controllers.registry import load_policy

    with pytest.raises(exc, match=match):
        load_policy(spec, **kw)


# ---------------------------------------------------------------------------- scripts
_script = load_script


def _no_work(*args, **kwargs):
    raise AssertionError("the work started before the arguments were checked")


@pytest.fixture
def scripts(monkeypatch):
    mods = {n: _script(n) for n in ("evaluate", "rollout", "closed_loop", "poles")}
    monkeypatch.setattr(mods["evaluate"], "evaluate_policy_on_suite", _no_work)
    monkeypatch.setattr(mods["rollout"], "rollout", _no_work)
    monkeypatch.setattr(mods["closed_loop"], "check_policy", _no_work)
    monkeypatch.setattr(mods["poles"], "run_pole_study", _no_work)
    for m in ("evaluate", "rollout", "closed_loop"):
        monkeypatch.setattr(mods[m], "load_policy", _no_work)
    return mods


@pytest.mark.parametrize("name, argv, match", [
    ("closed_loop", ["--step", "0"], "--step must be a finite real number > 0, got 0.0"),
    ("closed_loop", ["--step", "-1"], "--step"), ("closed_loop", ["--wind-max", "-1"], "--wind-m"),
    ("closed_loop", ["--step", "9"], r"--step \(9 m/s\) must not exceed --wind-max"),
    ("closed_loop", ["--settle", "-5"], r"--settle must be a finite real number >= 0.1"),
    ("closed_loop", ["--heaviness", "nan"], "--heaviness"),
    ("closed_loop", ["--wind-max", "100"], r"--wind-max .* in \[0, 13.2892\]"),
    ("evaluate", ["--wind-max", "nan"], "--wind-max"), ("evaluate", ["--a-z-scale", "0"], "--a-z"),
    ("evaluate", ["--heaviness", "-1.5"], "--heaviness must be a finite real number > -1"),
    ("rollout", ["--wind", "100", "0", "0"], "--wind = .* above the holdable envelope"),
    ("rollout", ["--wind", "0", "0", "400"], "--wind = .* vertical"),
    ("rollout", ["--seconds", "0"], "--seconds must be a finite real number >= 0.1"),
    ("rollout", ["--seed", "-1"], "--seed must be an integer >= 0"),
    ("poles", ["--dpi", "0"], r"--dpi must be an integer in \[1, 1200\]"),
    ("poles", ["--envelope-directions", "nan"], "--envelope-directions contains NaN"),
])
def test_script_arguments_are_checked_before_the_work(scripts, tmp_path, capsys, name, argv,
                                                      match):
    with pytest.raises(SystemExit) as info:
        scripts[name].main(argv + ["--out", str(tmp_path / "out")])
    assert info.value.code == 2
    assert re.search(match, capsys.readouterr().err)


@pytest.mark.parametrize("name", ["evaluate", "rollout", "closed_loop", "poles"])
def test_an_unwritable_out_is_refused_before_the_work(scripts, tmp_path, capsys, name):
    blocker = tmp_path / "file"
    blocker.write_text("x")  # a folder below a file cannot be made, not even by root
    with pytest.raises(SystemExit) as info:
        scripts[name].main(["--out", str(blocker / "out")])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "--out" in err and "cannot write there" in err


def test_a_policy_that_does_not_load_whole_stops_the_script(scripts, tmp_path, capsys,
                                                            monkeypatch):
    from agents.controllers.registry import load_policy

    monkeypatch.setattr(scripts["rollout"], "load_policy", load_policy)
    d = _policy_folder(tmp_path, ("model.zip",))
    with pytest.raises(SystemExit) as info:
        scripts["rollout"].main(["--policy", str(d), "--out", str(tmp_path / "out")])
    assert info.value.code == 2
    assert "--policy" in (err := capsys.readouterr().err) and "vecnormalize.pkl" in err


def test_a_good_command_line_reaches_the_work(scripts, tmp_path):
    with pytest.raises(AssertionError, match="the work started"):
        scripts["poles"].main(["--out", str(tmp_path / "out")])
    assert (tmp_path / "out").is_dir()
    # gym.make with a wind inside the envelope still builds and runs
    env = gym.make("airship_gym/StationKeeping-v0", wind_max=13.0, wind_vertical_max=2.0)
    env.reset(seed=0)
    assert np.isfinite(env.step(env.action_space.sample())[1])


@pytest.mark.parametrize("wind_max", [5.0, 13.0])
def test_the_turbulence_bound_is_the_intensity_at_wind_max_exactly(wind_max):
    """A configuration's turbulence is judged at the mean wind ``wind_max`` along one axis:
    the scale that puts its largest sigma 1e-4 under a third of the holdable wind is accepted,
    1e-4 over it refused (sigma grows with the mean wind, so judging it at any other wind
    moves the edge by more than that)."""
    from airship_gym.simulation.wind import turbulence_from_spec

    edge = Envelope.of(AirshipParams.as800()).turbulence_sigma
    unit = float(np.max(turbulence_from_spec(1.0, (wind_max, 0.0, 0.0)).sigma))
    for f, ok in ((1.0 - 1e-4, True), (1.0 + 1e-4, False)):
        scale = f * edge / unit
        if ok:
            StationKeepingEnv(wind_max=wind_max, turbulence=scale)
        else:
            with pytest.raises(ValueError, match=f"turbulence at wind_max = {wind_max} m/s has "
                                                 f"an intensity of {f * edge:.3g} m/s"):
                StationKeepingEnv(wind_max=wind_max, turbulence=scale)


@pytest.mark.parametrize("value, said", [
    (np.array([1.0, 2.0 + 0.5j, 3.0]), "complex values (imaginary part at index [1])"),
    (np.array([[1.0, 2.0], [3.0, 4.0 - 1j]]), "complex values (imaginary part at index [1, 1])"),
    (np.array([1.0 + 0j, 2.0]), "complex values (imaginary parts zero: pass its .real)"),
    (np.array([True, False]), "boolean values: "),
    (np.array(["a", "b"]), "string values: "),
])
def test_a_non_real_array_is_refused_saying_what_it_holds(value, said):
    """The complex ones say where the first imaginary part is, or that there is none; the
    others say only what they hold."""
    with pytest.raises(InputTypeError) as e:
        check_array(value, "x", (None,) * value.ndim)
    assert f"x must hold real numbers, got {said}" in str(e.value)
    if value.dtype.kind != "c":
        assert "imaginary" not in str(e.value)


def test_the_episode_config_bounds_the_heaviness_range_itself():
    """``EpisodeConfig`` refuses a heaviness of -1 or below (no mass left) on its own, not only
    through the env, and names the range; the CG height range has no such bound there (its
    validity is the airship's, checked when the airship is built)."""
    from airship_gym.envs.sampling import EpisodeConfig
    from airship_gym.parameters.uncertainty import ParameterDistribution

    dist = ParameterDistribution({"J_x": (32.0, 50.0)})
    for bad in ((-1.0, 0.0), (-3.0, -2.0)):
        with pytest.raises(ValueError, match=r"heaviness_range\[0\] must be a finite real "
                                             r"number > -1"):
            EpisodeConfig(randomize=True, parameters=dist, heaviness_range=bad)
    ok = EpisodeConfig(randomize=True, parameters=dist, heaviness_range=(-0.99, 0.5))
    assert tuple(ok.heaviness_range) == (-0.99, 0.5)
    ok = EpisodeConfig(randomize=True, parameters=dist, a_z_range=(-1.5, 0.7))
    assert tuple(ok.a_z_range) == (-1.5, 0.7)


def test_describe_shortens_a_value_past_its_limit_and_names_its_type():
    """``describe``: ``repr`` up to ``limit`` characters as it is, a longer one cut to
    ``limit - 3`` characters and ``...``; the type follows everything but floats and arrays."""
    from airship_gym.util.validation import describe

    assert describe("x" * 78) == repr("x" * 78) + " (str)"  # 80 characters: kept
    assert describe("x" * 79) == repr("x" * 79)[:77] + "... (str)"  # 81: cut
    assert describe(2.5) == "2.5" and describe(3) == "3 (int)"
    assert describe([1, 2], limit=6) == "[1, 2] (list)"
    assert describe([1, 2, 3], limit=6) == "[1,... (list)"
    assert describe(np.array([1.0, 2.0])) == "array([1., 2.], dtype=float64)"
    assert describe("a\nb") == "'a\\nb' (str)"


@pytest.mark.parametrize("name, low, high", [
    ("heaviness", 0.05, -0.05), ("J_x", 50.0, 32.0), ("a_z", 0.7, 0.7 - 1e-9)])
def test_a_reversed_parameter_range_is_refused_on_every_path(tmp_path, name, low, high):
    """``low > high`` (even by 1e-9) is refused by the distribution itself, by
    :meth:`with_ranges`, from a parameter file and through the env, each naming the range;
    ``low == high`` is a fixed value: every draw is that value."""
    import yaml

    from airship_gym.parameters.uncertainty import ParameterDistribution

    with pytest.raises(ValueError, match=rf"ranges\['{name}'\] must be finite with low <= high"):
        ParameterDistribution({name: (low, high)})
    with pytest.raises(ValueError, match=rf"ranges\['{name}'\] must be finite with low <= high"):
        ParameterDistribution.from_file().with_ranges(**{name: (low, high)})
    with pytest.raises(ValueError, match=rf"parameter_ranges\['{name}'\] must have low <= high"):
        StationKeepingEnv(randomize=True, parameter_ranges={name: (low, high)})
    data = yaml.safe_load((Path(airship_gym.__file__).parent / "data" / "as800.yaml").read_text())
    key = "mass" if name == "heaviness" else name  # the file's mass range is the heaviness's
    (group,) = [g for g, v in data.items() if isinstance(v, dict) and "range" in v.get(key, {})]
    data[group][key]["range"] = [low, high]
    path = tmp_path / "reversed.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ValueError, match="low <= high"):
        ParameterDistribution.from_file(path)
    fixed = ParameterDistribution({name: (low, low)})
    for z in (0.0, 0.5, 0.999):
        assert fixed.values(np.array([z]))[name] == low
