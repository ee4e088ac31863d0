"""The airship drawn from its uncertainty: a distribution over the estimated parameters.

Every AS800 value but the geometry is an engineering estimate (tag E in
``airship_gym/data/as800.yaml``). The data file gives each estimate that matters for station
keeping a ``range: [low, high]`` with a one-line ``why``; :class:`ParameterDistribution` draws
each uniformly and independently. The range of ``mass`` is of the heaviness
``(m - m_B) / m_B``; every other range is in the field's own unit (degree fields in degrees in
the file, radians here).

The environments draw one airship per episode with ``randomize=True``
(:func:`airship_gym.envs.sampling.sample_episode`); the evaluation suite ``mismatch`` uses
fixed, named airships and draws of this distribution.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources

import numpy as np
import yaml

from .airship import _DEGREE_FIELDS, _GROUP_PREFIX, NON_PARAMETER_GROUPS, AirshipParams

__all__ = ["HEAVINESS", "PACKED_FIELDS", "ParameterDistribution"]

#: Name of the heaviness ``(m - m_B) / m_B`` among the distribution's fields (it replaces
#: ``mass``).
HEAVINESS = "heaviness"
#: Fields :func:`airship_gym.dynamics.draws.parameter_vector` writes into the compiled model's
#: parameter vector directly (those of the data file's ranges, and a few more): a draw over
#: these needs no :class:`~airship_gym.parameters.AirshipParams` to be flown.
PACKED_FIELDS = frozenset({HEAVINESS, "a_x", "a_z", "J_x", "J_y", "J_z", "J_xz", "C_D0",
                           "eta_Cdc", "eta_k", "fin_lift_slope", "fin_stall_angle",
                           "fin_efficiency", "fin_control_slope", "thrust_max",
                           "tail_thrust_max"})


def _ranges_from_mapping(data) -> dict[str, tuple[float, float, str]]:
    out = {}
    for group, entries in data.items():
        if group == "name" or group in NON_PARAMETER_GROUPS or not isinstance(entries, Mapping):
            continue
        prefix = _GROUP_PREFIX.get(group, "")
        for key, entry in entries.items():
            if not isinstance(entry, Mapping) or "range" not in entry:
                continue
            name = prefix + key
            lo, hi = entry["range"]
            if name == "mass":
                name = HEAVINESS
            elif name in _DEGREE_FIELDS:
                lo, hi = math.radians(float(lo)), math.radians(float(hi))
            out[name] = (lo, hi, str(entry.get("why", "")))
    return out


@dataclass(frozen=True)
class ParameterDistribution:
    """Independent uniform ranges over airship parameters.

    Parameters
    ----------
    ranges : mapping
        ``field -> (low, high)`` (or ``(low, high, why)``): input fields of
        :class:`~airship_gym.parameters.airship.AirshipParams` in their own units, or
        ``"heaviness"``.
    base : AirshipParams, optional
        The airship the draws modify (the AS800 if omitted).
    calm_trim_only : bool, optional
        Draw only airships that have a station-keeping trim in calm air. A light airship
        (heaviness ``h < 0``) with the CG aft of ``a_x* = x_e h / (1 + h)`` (``x_e`` the
        engines' arm ahead of the CV), or a heavy one with the CG ahead of it, has none: its
        hull pitches so that the vertical thrust it needs lies past the vectoring's 90 deg
        limit (:meth:`has_calm_trim`). Such a draw's ``a_x`` is mirrored to ``-a_x``, which
        always lies on the other side: the uniform of ``a_x`` becomes ``1 - z``, so no more
        numbers are drawn. Needs an ``a_x`` range centred on 0 and a base airship with
        ``a_x = 0`` (the AS800's). Default False.

    Raises
    ------
    ValueError
        For an unknown field, a non-finite bound, ``low > high``, or a range whose end makes
        the airship invalid (each end is tried when the distribution is built, so a bad range
        fails here and not in an episode); for ``calm_trim_only`` with an ``a_x`` range not centred
        on 0 or a base airship's ``a_x`` not 0.
    TypeError
        For ``calm_trim_only`` not a bool.
    """

    ranges: Mapping
    base: AirshipParams | None = None
    calm_trim_only: bool = False

    def __post_init__(self) -> None:
        base = self.base if self.base is not None else AirshipParams.as800()
        object.__setattr__(self, "base", base)
        if not isinstance(self.calm_trim_only, (bool, np.bool_)):
            raise TypeError(f"calm_trim_only must be True or False, got {self.calm_trim_only!r}")
        object.__setattr__(self, "calm_trim_only", bool(self.calm_trim_only))
        if not isinstance(self.ranges, Mapping):
            raise TypeError(f"ranges must be a mapping field -> (low, high), got "
                            f"{type(self.ranges).__name__}")
        fields = {r[0] for r in base.table()} | {HEAVINESS}
        clean: dict[str, tuple[float, float]] = {}
        why: dict[str, str] = {}
        for name, r in self.ranges.items():
            if name not in fields or name == "mass":
                raise ValueError(f"ranges: unknown parameter {name!r}; valid: heaviness and "
                                 "the numeric input fields of AirshipParams")
            try:
                lo, hi = float(r[0]), float(r[1])
            except (TypeError, ValueError, IndexError, KeyError):
                raise ValueError(f"ranges[{name!r}] must be (low, high), got {r!r}") from None
            if isinstance(r[0], bool) or isinstance(r[1], bool):
                raise TypeError(f"ranges[{name!r}] must hold numbers, got {r!r}")
            if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi:
                raise ValueError(f"ranges[{name!r}] must be finite with low <= high, got "
                                 f"({lo}, {hi})")
            clean[name] = (lo, hi)
            why[name] = str(r[2]) if len(r) > 2 else ""
        object.__setattr__(self, "ranges", clean)
        object.__setattr__(self, "why", why)
        object.__setattr__(self, "names", tuple(clean))
        for name, (lo, hi) in clean.items():
            for v in (lo, hi):
                try:
                    self._apply({name: v})
                except ValueError as e:
                    raise ValueError(f"ranges[{name!r}] = ({lo}, {hi}) makes the airship "
                                     f"invalid at {v}: {e}") from None
        if self.calm_trim_only and "a_x" in clean:
            lo, hi = clean["a_x"]
            if lo != -hi or base.a_x != 0.0:
                raise ValueError(f"calm_trim_only mirrors a_x to -a_x: it needs the a_x range "
                                 f"centred on 0 and the base airship's a_x = 0, got range "
                                 f"({lo}, {hi}) and a_x = {base.a_x}")

    @classmethod
    def from_file(cls, path=None, base: AirshipParams | None = None) -> ParameterDistribution:
        """The ranges written in a parameter file (the packaged AS800 file if omitted)."""
        if path is None:
            text = resources.files("airship_gym").joinpath("data/as800.yaml").read_text()
            source = "as800.yaml"
        else:
            with open(path) as fh:
                text = fh.read()
            source = str(path)
        data = yaml.safe_load(text)
        if not isinstance(data, Mapping):
            raise ValueError(f"{source}: expected a mapping of parameter groups")
        try:
            ranges = _ranges_from_mapping(data)
        except (TypeError, ValueError) as e:
            raise ValueError(f"{source}: bad range ({e})") from None
        if base is None and path is not None:
            base = AirshipParams.from_file(path)
        return cls(ranges, base)

    @property
    def n_uniforms(self) -> int:
        """How many uniforms :meth:`draw` consumes (one per field)."""
        return len(self.names)

    def with_ranges(self, calm_trim_only: bool | None = None, **changes) -> ParameterDistribution:
        """A copy with some ranges replaced (``name=(low, high)``) or removed (``name=None``),
        and ``calm_trim_only`` set (kept if None)."""
        r = {k: (*v, self.why.get(k, "")) for k, v in self.ranges.items()}
        for k, v in changes.items():
            if v is None:
                r.pop(k, None)
            else:
                r[k] = v
        flag = self.calm_trim_only if calm_trim_only is None else calm_trim_only
        return ParameterDistribution(r, self.base, flag)

    def has_calm_trim(self, heaviness: float, a_x: float) -> bool:
        """Whether an airship of this base with ``heaviness`` and CG offset ``a_x`` has a
        station-keeping trim in calm air: ``h ((1 + h) a_x - h x_e) <= 0``.

        The engines' thrust must be vertical and carry the buoyancy mismatch; the pitch
        settles where ``tan(theta) = -((1 + h) a_x - h x_e) / ((1 + h) a_z - h z_e)``, and the
        vectoring ``sign(h) pi / 2 - theta`` stays inside +/-90 deg only while ``theta`` has
        the sign of ``h`` (``tests/airship_gym/analysis/test_analysis.py`` pins this against
        the trim solver)."""
        h = float(heaviness)
        return h * ((1.0 + h) * float(a_x) - h * self.base.engine_x) <= 0.0

    def uniforms(self, z, scale: float = 1.0) -> np.ndarray:
        """The uniforms the airship of ``z`` is made of: ``z`` itself, or with
        ``calm_trim_only`` and a draw that has no calm-air trim (at this ``scale``), ``z`` with
        the uniform of ``a_x`` replaced by ``1 - z`` (``a_x`` mirrored to ``-a_x``).
        :meth:`values` and :meth:`draw` apply it; so does
        :func:`airship_gym.dynamics.draws.parameter_vector`."""
        z = np.asarray(z, dtype=np.float64)
        if not self.calm_trim_only or "a_x" not in self.ranges:
            return z
        values = self._raw_scaled_values(z, scale)
        if self.has_calm_trim(values.get(HEAVINESS, self.base.heaviness), values["a_x"]):
            return z
        z = z.copy()
        i = self.names.index("a_x")
        z[i] = 1.0 - z[i]
        return z

    def _raw_values(self, z) -> dict[str, float]:
        z = np.asarray(z, dtype=np.float64)
        if z.shape != (self.n_uniforms,):
            raise ValueError(f"z must have shape ({self.n_uniforms},), got {z.shape}")
        return {n: lo + (hi - lo) * float(zi)
                for (n, (lo, hi)), zi in zip(self.ranges.items(), z, strict=True)}

    def values(self, z) -> dict[str, float]:
        """The field values of uniforms ``z`` in [0, 1) (one per field, in :attr:`names`;
        with ``calm_trim_only``, of :meth:`uniforms` ``z``)."""
        return self._raw_values(self.uniforms(z))

    def _apply(self, values: Mapping) -> AirshipParams:
        changes = {k: v for k, v in values.items() if k != HEAVINESS}
        if HEAVINESS in values:  # one replace: mass = (1 + heaviness) rho Vol
            changes["mass"] = (1.0 + values[HEAVINESS]) * self.base.rho * self.base.volume
        if ("thrust_max" in changes and "thrust_min" not in changes
                and self.base.thrust_min != 0.0):
            # the drawn thrust is a gain on the engines: reverse thrust scales with it (as
            # the compiled model's parameter vector holds it: thrust_min / thrust_max)
            changes["thrust_min"] = (self.base.thrust_min * changes["thrust_max"]
                                     / self.base.thrust_max)
        return self.base.replace(**changes) if changes else self.base

    def _scaled_values(self, z, scale: float) -> dict[str, float]:
        return self._raw_scaled_values(self.uniforms(z, scale), scale)

    def _raw_scaled_values(self, z, scale: float) -> dict[str, float]:
        values = self._raw_values(z)
        if scale != 1.0:
            if not (0.0 <= scale <= 1.0):
                raise ValueError(f"scale must be in [0, 1], got {scale!r}")
            for n, v in values.items():
                nominal = self.base.heaviness if n == HEAVINESS else getattr(self.base, n)
                values[n] = nominal + scale * (v - nominal)
        return values

    def draw(self, z, scale: float = 1.0) -> AirshipParams:
        """The airship of uniforms ``z`` (see :meth:`values`); ``scale`` in [0, 1] shrinks
        every range about the base airship's value (0: the base airship; a curriculum)."""
        return self._apply(self._scaled_values(z, scale))

    def sample(self, rng: np.random.Generator) -> AirshipParams:
        """One airship drawn with ``rng``."""
        return self.draw(rng.random(self.n_uniforms))

    def table(self) -> list[tuple[str, float, float, float, str]]:
        """Rows ``(field, nominal, low, high, why)``."""
        rows = []
        for n, (lo, hi) in self.ranges.items():
            nominal = self.base.heaviness if n == HEAVINESS else getattr(self.base, n)
            rows.append((n, float(nominal), lo, hi, self.why.get(n, "")))
        return rows
