"""The compiled kernels never index outside their arrays.

Numba does not check indices by default, so an index past an array's end reads (or writes)
whatever memory lies there, silently. This test compiles every kernel afresh with
``NUMBA_BOUNDSCHECK=1`` (a new cache folder, so no cached machine code is reused) in a child
process and flies each entry point that calls them: the model's right-hand side alone and in a
batch, the simulator, the turbulence filter, the trim and the linearization, the env (v0 and
the robust v1, with every part on, the observed actuators, the disturbance observer and the
privileged block included) and the vector env. Any out-of-bounds index raises
``IndexError`` there.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

from tests.helpers import ROOT

SCRIPT = textwrap.dedent("""
    import numpy as np
    import gymnasium as gym
    import airship_gym as ag
    from airship_gym.analysis import linearize, trim_station_keeping
    from airship_gym.simulation.wind import DrydenTurbulence

    m = ag.AirshipModel()
    rng = np.random.default_rng(0)
    x = rng.normal(size=(8, 12)) * 0.1
    u = np.tile([10.0, 10.0, 0.1, 0.0, 0.0, 0.0, 0.0], (8, 1))
    m.derivatives(x[0], u[0], wind_ned=(0.0, 2.0, 0.0))
    m.derivatives(x, u, wind_ned=(0.0, 2.0, 0.0))
    sim = ag.Simulator(m, ag.ConstantWind((-2.0, 0.0, 0.0)), state=x[0])
    for _ in range(3):
        sim.step(u[0])
    DrydenTurbulence((-3.0, 1.0, 0.0), seed=1).series(64, 0.1)
    tr = trim_station_keeping(m, wind_ned=(-3.0, 0.0, 0.0))
    linearize(m, tr.state, tr.action, tr.wind_ned)
    for env_id, kwargs in (("airship_gym/StationKeeping-v0", {}),
                           ("airship_gym/StationKeeping-v1", {"command_delay": True}),
                           ("airship_gym/StationKeeping-v0",
                            {"turbulence": 1.0, "gusts": True, "randomize": True,
                             "actuators": True, "sensor_noise": True, "integrator": True,
                             "observe_actuators": True, "observe_disturbance": True,
                             "privileged": True})):
        env = gym.make(env_id, **kwargs)
        env.reset(seed=0)
        for _ in range(20):
            env.step(env.action_space.sample())
        env.close()
        venv = gym.make_vec(env_id, num_envs=5, vectorization_mode="vector_entry_point",
                            **kwargs)
        venv.reset(seed=0)
        for _ in range(20):
            venv.step(venv.action_space.sample())
        venv.close()
    print("every kernel ran with bounds checked")
""")


def test_every_compiled_kernel_stays_inside_its_arrays(tmp_path):
    env = {**os.environ, "NUMBA_BOUNDSCHECK": "1", "NUMBA_CACHE_DIR": str(tmp_path / "nbc"),
           "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    r = subprocess.run([sys.executable, "-c", SCRIPT], cwd=tmp_path, env=env,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "every kernel ran with bounds checked" in r.stdout
