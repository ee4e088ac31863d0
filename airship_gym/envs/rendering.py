"""Drawing of the station-keeping scene: a top view and a side view, with pygame-ce.

pygame is imported lazily, when the first frame is drawn; without it
:class:`gymnasium.error.DependencyNotInstalled` says how to install it. ``"rgb_array"`` frames
are drawn on an off-screen surface (no display needed); ``"human"`` opens a window, and on a
machine without a display falls back to SDL's dummy video driver, so it runs headless too.

Left panel, top view: north up, east right, centred on the station. Right panel, side view in
the vertical plane of the heading: forward (along the heading) right, up up. Both show the
station and its radius, the hull outline (the exact orthographic outline of the ellipsoid),
the nose, gondola and fins, each engine's thrust vector (0.3 m per N) and the tail motor's
(0.5 m per N), a trail of the last 20 s, and a wind arrow with its speed.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from ..dynamics import core
from ..parameters.airship import AirshipParams

__all__ = ["Snapshot", "StationKeepingRenderer"]

_BG = (246, 248, 252)
_GRID = (225, 229, 238)
_HULL = (200, 208, 222)
_HULL_EDGE = (60, 70, 95)
_NOSE = (200, 40, 40)
_THRUST = (230, 120, 0)
_TAIL = (150, 60, 200)
_FIN = (90, 100, 130)
_STATION = (20, 140, 60)
_TRAIL = (120, 150, 220)
_WIND = (30, 90, 200)
_TEXT = (30, 30, 40)
_THRUST_M_PER_N = 0.3
_TAIL_M_PER_N = 0.5


@dataclass
class Snapshot:
    """Everything one frame shows.

    Attributes
    ----------
    state : ndarray (12,)
        Airship state.
    station : ndarray (3,)
        Station point, NED, m.
    wind_ned : ndarray (3,)
        Wind, NED, m/s.
    action_physical : ndarray (7,)
        The applied command in physical units (thrusts N, angles rad).
    radius : float
        Station radius, m.
    params : AirshipParams
        Geometry (hull, engines, fins, tail motor).
    trail : ndarray (K, 3)
        Recent NED positions of the CV, oldest first.
    time : float
        Episode time, s.
    distance : float
        Distance of the CV to the station, m.
    """

    state: np.ndarray
    station: np.ndarray
    wind_ned: np.ndarray
    action_physical: np.ndarray
    radius: float
    params: AirshipParams
    trail: np.ndarray
    time: float = 0.0
    distance: float = 0.0


def _import_pygame():
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    try:
        import pygame
    except ImportError as exc:
        from gymnasium.error import DependencyNotInstalled

        raise DependencyNotInstalled(
            "rendering needs pygame-ce: pip install pygame-ce (or "
            "pip install \"gymnasium[classic-control]\")") from exc
    return pygame


class StationKeepingRenderer:
    """Draws :class:`Snapshot` frames; one per environment, created at the first ``render()``.

    Parameters
    ----------
    render_mode : {"rgb_array", "human"}
    fps : int
        Frame rate of the ``"human"`` window.
    panel : int
        Side of each square panel, pixels (frames are ``panel`` x ``2 panel``).
    view_extent : float
        Half-width of the view about the station, m; widened when the airship is further out.
    """

    def __init__(self, render_mode: str = "rgb_array", fps: int = 10, panel: int = 400,
                 view_extent: float = 25.0) -> None:
        if render_mode not in ("rgb_array", "human"):
            raise ValueError(f"render_mode must be 'rgb_array' or 'human', got {render_mode!r}")
        self.render_mode = render_mode
        self.fps = int(fps)
        self.panel = int(panel)
        self.view_extent = float(view_extent)
        self.pg = _import_pygame()
        self.pg.font.init()
        self._font = self.pg.font.Font(None, max(14, self.panel // 22))
        self._surface = self.pg.Surface((2 * self.panel, self.panel))
        self._window = None
        self._clock = None

    # ------------------------------------------------------------------ geometry
    @staticmethod
    def _views(psi: float) -> tuple[np.ndarray, np.ndarray]:
        """2x3 projectors from NED onto (screen right, screen up) of each panel."""
        top = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])  # east right, north up
        side = np.array([[math.cos(psi), math.sin(psi), 0.0], [0.0, 0.0, -1.0]])
        return top, side

    def _to_px(self, xy: np.ndarray, offset: int, scale: float) -> list[tuple[float, float]]:
        c = self.panel / 2
        pts = np.atleast_2d(xy)
        return [(offset + c + scale * p[0], c - scale * p[1]) for p in pts]

    # ------------------------------------------------------------------ drawing
    def draw(self, s: Snapshot) -> np.ndarray:
        """The frame of ``s`` as an (H, W, 3) uint8 array."""
        pg = self.pg
        surf = self._surface
        surf.fill(_BG)
        x = np.asarray(s.state, dtype=float)
        p = s.params
        R = np.array(core.dcm_ned_to_body(x[3], x[4], x[5])).reshape(3, 3).T  # body -> NED
        pos = x[:3] - np.asarray(s.station, dtype=float)
        rel_trail = (np.asarray(s.trail, dtype=float).reshape(-1, 3)
                     - np.asarray(s.station, dtype=float))
        extent = max(self.view_extent, 1.15 * float(np.max(np.abs(pos))) + p.length / 2)
        scale = self.panel / (2.0 * extent)
        top, side = self._views(x[5])
        semi = np.diag([p.length / 2, p.diameter / 2, p.diameter / 2])

        def body(pt):  # body point -> NED relative to the station
            return pos + R @ np.asarray(pt, dtype=float)

        for k, (Pj, title) in enumerate(((top, "top view (N up, E right)"),
                                         (side, "side view (along heading, up)"))):
            off = k * self.panel
            # grid every 10 m, station and radius
            step = 10.0 * max(1, round(extent / 30.0))
            for g in np.arange(-math.floor(extent / step) * step, extent + 1e-9, step):
                a = self._to_px(np.array([[g, -extent], [g, extent]]), off, scale)
                b = self._to_px(np.array([[-extent, g], [extent, g]]), off, scale)
                pg.draw.line(surf, _GRID, a[0], a[1])
                pg.draw.line(surf, _GRID, b[0], b[1])
            c = self._to_px(np.zeros(2), off, scale)[0]
            pg.draw.circle(surf, _STATION, c, max(2, s.radius * scale), width=2)
            pg.draw.line(surf, _STATION, (c[0] - 6, c[1]), (c[0] + 6, c[1]), 2)
            pg.draw.line(surf, _STATION, (c[0], c[1] - 6), (c[0], c[1] + 6), 2)
            # trail
            if len(rel_trail) > 1:
                pg.draw.lines(surf, _TRAIL, False,
                              self._to_px(rel_trail @ Pj.T, off, scale), 2)
            # hull: projection of the ellipsoid {R D u : |u| <= 1} is the ellipse of
            # shape M = (Pj R D)(Pj R D)^T about the projected CV
            B = Pj @ R @ semi
            L = np.linalg.cholesky(B @ B.T + 1e-12 * np.eye(2))
            t = np.linspace(0.0, 2.0 * math.pi, 48, endpoint=False)
            outline = (Pj @ pos)[None, :] + (L @ np.vstack([np.cos(t), np.sin(t)])).T
            px = self._to_px(outline, off, scale)
            pg.draw.polygon(surf, _HULL, px)
            pg.draw.polygon(surf, _HULL_EDGE, px, width=2)
            # fins (X tail): a quadrilateral per fin
            chord = p.fin_area / 0.8
            r_root = 0.5 * p.diameter * math.sqrt(max(0.0, 1.0 - (2 * p.fin_x / p.length) ** 2))
            r_tip = max(r_root + 0.8, p.fin_radius + 0.4)
            for gam in p.fin_angles:
                d = np.array([0.0, math.cos(gam), math.sin(gam)])
                quad = [body([p.fin_x + chord / 2, 0, 0] + r_root * d),
                        body([p.fin_x - chord / 2, 0, 0] + r_root * d),
                        body([p.fin_x - chord / 2, 0, 0] + r_tip * d),
                        body([p.fin_x + chord / 4, 0, 0] + r_tip * d)]
                pg.draw.polygon(surf, _FIN, self._to_px(np.array(quad) @ Pj.T, off, scale))
            # gondola and nose
            g = self._to_px(Pj @ body([p.engine_x, 0.0, p.engine_z]), off, scale)[0]
            pg.draw.circle(surf, _HULL_EDGE, g, max(3, 0.3 * scale))
            nose = self._to_px(Pj @ body([p.length / 2, 0, 0]), off, scale)[0]
            tip = self._to_px(Pj @ body([p.length / 2 + 1.5, 0, 0]), off, scale)[0]
            pg.draw.line(surf, _NOSE, nose, tip, 3)
            pg.draw.circle(surf, _NOSE, nose, 4)
            # thrust vectors
            u = np.asarray(s.action_physical, dtype=float)
            mu = u[2]
            dirb = np.array([math.cos(mu), 0.0, -math.sin(mu)])
            for side_sign, T in ((1.0, u[0]), (-1.0, u[1])):
                e = np.array([p.engine_x, side_sign * p.engine_y, p.engine_z])
                self._arrow(Pj @ body(e), Pj @ body(e + _THRUST_M_PER_N * T * dirb), off,
                            scale, _THRUST)
            tail = np.array([p.tail_x, 0.0, 0.0])
            self._arrow(Pj @ body(tail),
                        Pj @ body(tail + np.array([0.0, _TAIL_M_PER_N * u[6], 0.0])),
                        off, scale, _TAIL)
            # wind arrow in the panel corner
            w2 = Pj @ np.asarray(s.wind_ned, dtype=float)
            origin = np.array([off + 50.0, 50.0])
            tipw = origin + 8.0 * np.array([w2[0], -w2[1]])
            self._arrow_px(origin, tipw, _WIND)
            surf.blit(self._font.render("wind", True, _WIND), (off + 8, 28))
            surf.blit(self._font.render(title, True, _TEXT), (off + 8, self.panel - 22))
            pg.draw.line(surf, _GRID, (self.panel, 0), (self.panel, self.panel), 2)

        wspeed = float(np.linalg.norm(np.asarray(s.wind_ned)[:2]))
        text = (f"t {s.time:6.1f} s   d {s.distance:5.1f} m   wind {wspeed:4.1f} m/s"
                f"   roll {math.degrees(x[3]):5.1f}  pitch {math.degrees(x[4]):5.1f} deg")
        surf.blit(self._font.render(text, True, _TEXT), (8, 6))
        return np.ascontiguousarray(
            np.transpose(pg.surfarray.array3d(surf), (1, 0, 2)), dtype=np.uint8)

    def _arrow(self, a2, b2, off, scale, color) -> None:
        pa, pb = self._to_px(np.vstack([a2, b2]), off, scale)
        self._arrow_px(np.array(pa), np.array(pb), color)

    def _arrow_px(self, a: np.ndarray, b: np.ndarray, color) -> None:
        pg = self.pg
        d = b - a
        n = float(np.hypot(*d))
        if n < 1.0:
            pg.draw.circle(self._surface, color, a, 2)
            return
        pg.draw.line(self._surface, color, a, b, 3)
        u = d / n
        v = np.array([-u[1], u[0]])
        h = min(10.0, 0.4 * n)
        pg.draw.polygon(self._surface, color, [b, b - h * u + 0.5 * h * v, b - h * u - 0.5 * h * v])

    # ------------------------------------------------------------------ modes
    def render(self, s: Snapshot) -> np.ndarray | None:
        """``"rgb_array"``: the frame; ``"human"``: show it in a window, return None."""
        frame = self.draw(s)
        if self.render_mode == "rgb_array":
            return frame
        pg = self.pg
        if self._window is None:
            if (os.name == "posix" and not os.environ.get("DISPLAY")
                    and not os.environ.get("WAYLAND_DISPLAY")):
                os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
            pg.display.init()
            pg.display.set_caption("airship_gym station keeping")
            self._window = pg.display.set_mode(self._surface.get_size())
            self._clock = pg.time.Clock()
        pg.event.pump()
        self._window.blit(self._surface, (0, 0))
        pg.display.flip()
        self._clock.tick(self.fps)
        return None

    def close(self) -> None:
        """Close the window, if any (safe to call twice)."""
        if self._window is not None:
            self.pg.display.quit()
            self._window = None
