"""One episode of a policy, recorded: NPZ and CSV data, PNG plots, optional GIF of the frames."""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from agents.controllers.base import observation_kwargs
from agents.io import atomic_write, atomic_write_text
from airship_gym.dynamics import ACTION_NAMES, STATE_NAMES
from airship_gym.envs import ENV_ID
from airship_gym.envs.actions import action_to_physical

__all__ = ["rollout", "save_rollout", "plot_rollout", "save_gif"]


def rollout(policy, seed: int = 0, wind_ned=None, env_kwargs: dict | None = None,
            max_episode_steps: int = 1200, frames: bool = False,
            frame_every: int = 5) -> dict[str, Any]:
    """Run one episode of ``policy`` in ``gym.make(ENV_ID)``; return the recorded arrays.

    Keys: ``t`` (T+1,), ``states`` (T+1, 12), ``actions`` (T, 7, normalized), ``physical``
    (T, 7), ``rewards`` (T,), ``distance`` (T+1,), ``wind_ned`` (3,, the mean wind),
    ``winds`` (T+1, 3: the wind of each step, turbulence and gust included; the last row
    repeats the one before), ``terminated``, ``frames`` (list of RGB arrays if ``frames``).
    ``env_kwargs`` may hold ``gust`` (a ``Gust``: this episode's, as the reset option); the
    env gets what the policy observes (:func:`agents.controllers.base.observation_kwargs`) unless it
    says otherwise.
    """
    kw = {**observation_kwargs(policy), **dict(env_kwargs or {})}
    gust = kw.pop("gust", None)
    if frames:
        kw["render_mode"] = "rgb_array"
    env = gym.make(ENV_ID, max_episode_steps=max_episode_steps, **kw)
    options = {} if wind_ned is None else {"wind_ned": np.asarray(wind_ned, dtype=float)}
    if gust is not None:
        options["gusts"] = gust
    obs, info = env.reset(seed=seed, options=options or None)
    reset = getattr(policy, "reset", None)
    if reset is not None:  # start of the episode: zero the policy's memory
        reset()
    base = env.unwrapped
    low, high = base.model.action_low, base.model.action_high
    states, actions, rewards, dist = [base.state], [], [], [info["distance"]]
    winds = []
    imgs = [env.render()] if frames else []
    terminated = truncated = False
    k = 0
    while not (terminated or truncated):
        if getattr(policy, "privileged", False):  # an oracle is told the truth
            truth = {"state": base.state[None], "wind_ned": np.asarray(base.wind_ned)[None],
                     "current_wind_ned": base.current_wind_ned[None],
                     "params": [base.model.params], "station": np.asarray(base.station),
                     "low": low, "high": high}
            a = policy.act(obs[None], truth=truth)[0]
        else:
            a = policy.act(obs)
        a = np.clip(np.asarray(a, dtype=np.float64), -1, 1)
        obs, r, terminated, truncated, info = env.step(a)
        k += 1
        states.append(base.state)
        actions.append(a)
        rewards.append(r)
        dist.append(info["distance"])
        winds.append(info["wind_ned"])
        if frames and k % frame_every == 0:
            imgs.append(env.render())
    env.close()
    actions = np.array(actions)
    dt = float(base.dt)
    winds.append(winds[-1] if winds else base.current_wind_ned)
    return {"t": np.arange(len(states)) * dt, "states": np.array(states), "actions": actions,
            "physical": action_to_physical(actions, low, high), "rewards": np.array(rewards),
            "distance": np.array(dist), "wind_ned": base.wind_ned, "winds": np.array(winds),
            "terminated": bool(terminated), "seed": seed,
            "policy": getattr(policy, "name", "policy"), "frames": imgs,
            "radius": float(base.radius)}


def save_rollout(r: dict, out_dir: str | Path, stem: str = "rollout") -> list[Path]:
    """Write ``<stem>.npz`` and ``<stem>.csv`` (one row per control step)."""
    out = Path(out_dir)
    arrays = {k: v for k, v in r.items() if isinstance(v, np.ndarray)}

    def _npz(tmp):
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **arrays, policy=np.array(r["policy"]),
                                terminated=np.array(r["terminated"]))

    paths = [atomic_write(out / f"{stem}.npz", _npz)]
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["t", *STATE_NAMES, "distance", *(f"cmd_{n}" for n in ACTION_NAMES), "reward"])
    T = len(r["actions"])
    for k in range(T + 1):
        cmd = r["physical"][k] if k < T else [np.nan] * 7
        rew = r["rewards"][k] if k < T else np.nan
        w.writerow([f"{r['t'][k]:.2f}", *(f"{v:.6g}" for v in r["states"][k]),
                    f"{r['distance'][k]:.4f}", *(f"{v:.6g}" for v in cmd), f"{rew:.6g}"])
    paths.append(atomic_write_text(out / f"{stem}.csv", buf.getvalue()))
    return paths


def plot_rollout(r: dict, path: str | Path) -> Path:
    """PNG: ground track, altitude, attitude, actuators, distance, the wind of each step
    (turbulence and gusts) and the reward."""
    from airship_gym.util.plotting import atomic_savefig, pyplot

    plt = pyplot()
    s, t, u = r["states"], r["t"], r["physical"]
    tu = t[1:]
    fig, ax = plt.subplots(2, 4, figsize=(18, 7.5))
    a = ax[0, 0]
    a.plot(s[:, 1], s[:, 0], lw=1.2)
    a.plot(s[0, 1], s[0, 0], "ko", ms=4, label="start")
    a.add_patch(plt.Circle((0, 0), r["radius"], fill=False, ls="--", color="tab:green"))
    a.plot(0, 0, "g+", ms=10, label="station")
    w = r["wind_ned"]
    a.annotate("", xy=(3 * w[1], 3 * w[0]), xytext=(0, 0),
               arrowprops={"arrowstyle": "->", "color": "tab:red"})
    a.set(xlabel="East (m)", ylabel="North (m)", title="ground track (red: wind x 3 s)")
    a.axis("equal")
    a.legend(loc="best", fontsize=8)
    a = ax[0, 1]
    a.plot(t, -s[:, 2])
    a.set(xlabel="t (s)", ylabel="height above station (m)", title="altitude")
    a = ax[0, 2]
    for i, name in ((3, "roll"), (4, "pitch")):
        a.plot(t, np.degrees(s[:, i]), label=name)
    a.plot(t, np.degrees(np.unwrap(s[:, 5])), label="heading", alpha=0.7)
    a.set(xlabel="t (s)", ylabel="deg", title="attitude")
    a.legend(fontsize=8)
    a = ax[1, 0]
    a.plot(tu, u[:, 0], label="starboard T (N)")
    a.plot(tu, u[:, 1], label="port T (N)")
    a.plot(tu, u[:, 6], label="tail T (N)")
    a.set(xlabel="t (s)", title="thrust")
    a.legend(fontsize=8)
    a = ax[1, 1]
    for i, name in ((2, "vectoring"), (3, "elevator"), (4, "rudder"), (5, "aileron")):
        a.plot(tu, np.degrees(u[:, i]), label=name)
    a.set(xlabel="t (s)", ylabel="deg", title="vectoring and fins")
    a.legend(fontsize=8)
    a = ax[1, 2]
    a.plot(t, r["distance"], label="distance to station")
    a.axhline(r["radius"], ls="--", color="tab:green", lw=0.8)
    a.set(xlabel="t (s)", ylabel="m", title=f"distance (wind {np.linalg.norm(w[:2]):.1f} m/s "
          f"horizontal, {w[2]:+.1f} down)")
    a = ax[0, 3]
    W = r.get("winds")
    if W is None:
        W = np.tile(w, (len(t), 1))
    for i, (name, c) in enumerate((("north", "tab:blue"), ("east", "tab:orange"),
                                   ("down", "tab:green"))):
        a.plot(t, W[:, i], color=c, lw=1.0, label=name)
        a.axhline(w[i], color=c, ls="--", lw=0.8)
    a.set(xlabel="t (s)", ylabel="m/s", title="wind of each step (dashed: mean)")
    a.legend(fontsize=8)
    a = ax[1, 3]
    a.plot(t[1:], r["rewards"], lw=0.8)
    a.set(xlabel="t (s)", title=f"reward (return {np.sum(r['rewards']):.0f})")
    for a in ax.flat:
        a.grid(alpha=0.3)
    fig.suptitle(f"{r['policy']}: seed {r['seed']}" + (" (terminated)" if r["terminated"]
                                                         else ""))
    fig.tight_layout()
    atomic_savefig(fig, path)
    plt.close(fig)
    return Path(path)


def save_gif(frames: list, path: str | Path, fps: int = 10) -> Path:
    """Write the frames as an animated GIF (Pillow, installed with matplotlib)."""
    try:
        from PIL import Image
    except ImportError as exc:  # pragma: no cover
        raise ImportError("GIF output needs Pillow: pip install 'airship_gym[plot]'") from exc
    if not frames:
        raise ValueError("no frames recorded: run the rollout with frames=True")
    imgs = [Image.fromarray(np.asarray(f)) for f in frames]

    def _w(tmp):
        imgs[0].save(tmp, format="GIF", save_all=True, append_images=imgs[1:],
                     duration=int(1000 / fps), loop=0)

    return atomic_write(path, _w)
