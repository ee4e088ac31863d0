"""Airship parameters: a frozen dataclass with units, loaded from a data file with provenance.

Every physical value lives in a YAML file (``airship_gym/data/as800.yaml`` for the default
AS800) next to its unit and its provenance tag: ``P`` from the seed paper, ``D`` derived
exactly, ``E`` an engineering estimate with its assumption. :class:`AirshipParams` reads such a
file, validates every value, and computes the derived quantities of the seed paper once:
Lamb's added-mass factors, ``M_v``, ``J_v`` (Eq. 26), ``M_a``, ``J_a`` (Eq. 25), ``M_Ba``,
``J_Ba`` and the generalized mass matrix ``Mbar_a`` (Eq. 24) with its inverse.

All quantities are SI: m, kg, s, N, rad (angles in the data file are in degrees and are
converted on load).
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ..util.validation import InputTypeError, check_real, describe, is_real

__all__ = ["ACTUATOR_LIMIT_FIELDS", "AirshipParams", "actuator_limit_variants", "lamb_factors",
           "skew"]

#: A number YAML 1.1 (PyYAML) reads as a string: an exponent without a decimal point, "2e-2".
_EXPONENT_NUMBER = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+$")

#: YAML group -> prefix of the dataclass field names of that group.
_GROUP_PREFIX = {"fins": "fin_"}
#: Groups of the data file read by other loaders (the actuator and sensor models of
#: :mod:`airship_gym.envs.avionics`), not airship parameters.
NON_PARAMETER_GROUPS = frozenset({"actuators", "sensors", "actuator_limits"})
#: The input fields that are actuator limits (what a named variant of the data file's group
#: ``actuator_limits`` may replace).
ACTUATOR_LIMIT_FIELDS = ("thrust_min", "thrust_max", "vectoring_min", "vectoring_max",
                         "fin_max_deflection", "tail_thrust_max")
#: Input fields a parameter file may leave out, with the value they then take (files written
#: before the field existed read as before).
_OPTIONAL_FIELDS = {"thrust_min": 0.0}
#: Fields given in degrees in the data file, stored in radians.
_DEGREE_FIELDS = {"fin_angles", "fin_stall_angle", "fin_max_deflection", "vectoring_min",
                  "vectoring_max"}


def lamb_factors(fineness: float) -> tuple[float, float, float]:
    """Lamb's added-mass factors of a prolate spheroid.

    Parameters
    ----------
    fineness : float
        Length over diameter, ``L / D > 1``.

    Returns
    -------
    k1, k2, k_prime : float
        Axial, transverse and rotational (pitch/yaw) factors: the added masses are
        ``k1 m_B`` (axial) and ``k2 m_B`` (transverse), the added pitch and yaw inertia is
        ``k_prime I_air`` with ``I_air = m_B (L^2 + D^2) / 20``.

    Notes
    -----
    With eccentricity ``e = sqrt(1 - (D/L)^2)`` and ``l = ln((1 + e) / (1 - e))``::

        alpha0 = 2 (1 - e^2) / e^3 (l / 2 - e)
        beta0  = 1 / e^2 - (1 - e^2) / (2 e^3) l
        k1 = alpha0 / (2 - alpha0),  k2 = beta0 / (2 - beta0)
        k' = e^4 (beta0 - alpha0) / ((2 - e^2) (2 e^2 - (2 - e^2) (beta0 - alpha0)))

    (Lamb, Hydrodynamics, Sec. 373; Munk 1924). At fineness 4 this gives 0.0816, 0.8598,
    0.6079, Lamb's tabulated 0.082, 0.860, 0.608.
    """
    if not (math.isfinite(fineness) and fineness > 1.0):
        raise ValueError(f"fineness must be a finite number > 1, got {fineness!r}")
    e = math.sqrt(1.0 - 1.0 / fineness**2)
    ln = math.log((1.0 + e) / (1.0 - e))
    alpha0 = 2.0 * (1.0 - e**2) / e**3 * (0.5 * ln - e)
    beta0 = 1.0 / e**2 - (1.0 - e**2) / (2.0 * e**3) * ln
    k1 = alpha0 / (2.0 - alpha0)
    k2 = beta0 / (2.0 - beta0)
    d = beta0 - alpha0
    kp = e**4 * d / ((2.0 - e**2) * (2.0 * e**2 - (2.0 - e**2) * d))
    return k1, k2, kp


_VARIANTS: dict | None = None


def actuator_limit_variants() -> dict[str, dict]:
    """The named actuator-limit variants of the packaged data file (group
    ``actuator_limits``): name -> ``{"why": str, "limits": {field: value}}``, values in SI
    units (angles in rad) or the string ``"-thrust_max"`` (the airship's own maximum,
    negated), and ``"provenance"`` (field -> (unit, tag, note)). Read once."""
    global _VARIANTS
    if _VARIANTS is None:
        text = resources.files("airship_gym").joinpath("data/as800.yaml").read_text()
        group = _parse_yaml(text, "as800.yaml").get("actuator_limits") or {}
        out = {}
        for name, entries in group.items():
            limits, prov = {}, {}
            for key, entry in entries.items():
                if key == "why":
                    continue
                field_name = {"max_deflection": "fin_max_deflection"}.get(key, key)
                if field_name not in ACTUATOR_LIMIT_FIELDS:
                    raise ValueError(f"as800.yaml: actuator_limits.{name}.{key} is not an "
                                     f"actuator limit; valid: {list(ACTUATOR_LIMIT_FIELDS)}")
                value = entry["value"] if isinstance(entry, Mapping) else entry
                if value != "-thrust_max":
                    value = _file_value(field_name, value,
                                        f"as800.yaml: actuator_limits.{name}.{key}")
                limits[field_name] = value
                if isinstance(entry, Mapping):
                    prov[field_name] = (entry.get("unit", ""), entry.get("tag", ""),
                                        entry.get("note", ""))
            out[str(name)] = {"why": str(entries.get("why", "")), "limits": limits,
                              "provenance": prov}
        _VARIANTS = out
    return _VARIANTS


def skew(a: np.ndarray) -> np.ndarray:
    """Cross-product matrix ``[a]x`` with ``[a]x b = a x b``."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def _parse_yaml(text: str, source: str):
    """The YAML of a parameter file; a syntax error names the file and the line."""
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or type(exc).__name__
        raise ValueError(f"{source}: not a valid YAML parameter file ({problem}{at}); is it "
                         "complete?") from None


def _file_number(value, label: str, unit: str = ""):
    """One number of a parameter file: a real number (YAML's ``true``, strings, lists and
    mappings refused; ``2e-2``, a string to YAML 1.1, read as the number)."""
    if isinstance(value, str) and _EXPONENT_NUMBER.match(value.strip()):
        value = float(value)
    check_real(value, label + unit)
    return value


def _finite(value) -> bool:
    try:
        return math.isfinite(value)
    except OverflowError:  # an int beyond the float range
        return False


def _file_value(name: str, value, label: str):
    """The entry ``name`` of a parameter file in the dataclass' form (degrees to radians)."""
    if name == "mass" and value == "neutral":
        return value
    if name == "fin_angles":
        if not isinstance(value, (list, tuple)) or not value:
            raise InputTypeError(f"{label} must be a list of angles in degrees, got "
                                 f"{describe(value)}")
        return tuple(math.radians(_file_number(a, f"{label}[{i}]", " (deg)"))
                     for i, a in enumerate(value))
    if name in _DEGREE_FIELDS:
        return math.radians(_file_number(value, label, " (deg)"))
    return _file_number(value, label)


@dataclass(frozen=True)
class AirshipParams:
    """Physical parameters of an airship, SI units, with the seed paper's derived matrices.

    Build the default with :meth:`as800`, a user's own set with :meth:`from_file`, variants with
    :meth:`replace` or :meth:`with_heaviness`. Every field is validated; an invalid value raises
    ``ValueError`` naming the field.

    Attributes (input)
    ------------------
    length, diameter : float
        Hull length and diameter, m (an ellipsoid of revolution for the added masses).
    volume : float
        Envelope volume, m^3 (sets the buoyancy mass ``m_B = rho * volume``).
    rho, g : float
        Air density (kg/m^3) and gravity (m/s^2).
    mass : float
        Total mass ``m`` including the lifting gas, kg.
    a_x, a_z : float
        CG position relative to the CV in body axes, m (``OC = [a_x, 0, a_z]``).
    J_x, J_y, J_z, J_xz : float
        Vehicle inertia about the CV, kg m^2 (``J_xz`` the product of inertia).
    L_pdot : float
        Added roll inertia, kg m^2.
    C_D0, eta_Cdc, eta_k : float
        Axial drag coefficient on ``Vol^(2/3)``, cross-flow drag ``eta * C_dc``, Munk-moment
        efficiency.
    n_strips : int
        Number of Gauss-Legendre stations of the cross-flow integral.
    fin_angles : tuple of float
        Roll angle of each fin's span, rad, from +y towards +z.
    fin_area, fin_x, fin_radius, fin_lift_slope, fin_stall_angle, fin_efficiency,
    fin_control_slope, fin_max_deflection : float
        Fin area (m^2), aerodynamic-centre x (m) and radius (m), normal-force slope (1/rad),
        stall angle (rad), efficiency, control slope (1/rad), deflection limit (rad).
    engine_x, engine_y, engine_z : float
        Engine position (the two engines at ``(x, +y, z)`` and ``(x, -y, z)``), m.
    thrust_max : float
        Maximum thrust per engine, N.
    thrust_min : float
        Least thrust per engine, N (0: the propellers do not reverse; negative: they do, down
        to this thrust backwards). Must lie below ``thrust_max``.
    vectoring_min, vectoring_max : float
        Common vectoring-angle limits, rad (0 forward, +pi/2 up).
    tail_x, tail_thrust_max : float
        Tail motor position (m) and lateral thrust limit (N).

    Attributes (derived, computed once)
    -----------------------------------
    m, m_B : float
        Mass and buoyancy mass, kg.
    fineness, k1, k2, k_prime : float
        Fineness ratio and Lamb's factors.
    OC : ndarray (3,)
        CG offset from the CV, m.
    J, M_v, J_v, M_a, J_a, M_Ba, J_Ba : ndarray (3, 3)
        Vehicle inertia about the CV, added mass and inertia (Eq. 26), apparent mass and inertia
        (Eq. 25), apparent buoyancy mass and inertia (``J_B`` is that of the displaced air,
        ``m_B (b^2 + c^2) / 5`` etc. for the spheroid).
    Mbar_a, Mbar_a_inv : ndarray (6, 6)
        Generalized apparent mass matrix of Eq. 24 and its inverse.
    """

    name: str
    length: float
    diameter: float
    volume: float
    rho: float
    g: float
    mass: float
    a_x: float
    a_z: float
    J_x: float
    J_y: float
    J_z: float
    J_xz: float
    L_pdot: float
    C_D0: float
    eta_Cdc: float
    eta_k: float
    n_strips: int
    fin_angles: tuple
    fin_area: float
    fin_x: float
    fin_radius: float
    fin_lift_slope: float
    fin_stall_angle: float
    fin_efficiency: float
    fin_control_slope: float
    fin_max_deflection: float
    engine_x: float
    engine_y: float
    engine_z: float
    thrust_max: float
    vectoring_min: float
    vectoring_max: float
    tail_x: float
    tail_thrust_max: float
    thrust_min: float = 0.0
    #: Per-field (unit, tag, note) from the data file; informational only.
    provenance: Mapping = field(default_factory=dict, compare=False, repr=False)

    # derived, set in __post_init__
    m: float = field(init=False, repr=False)
    m_B: float = field(init=False, repr=False)
    fineness: float = field(init=False, repr=False)
    k1: float = field(init=False, repr=False)
    k2: float = field(init=False, repr=False)
    k_prime: float = field(init=False, repr=False)
    OC: np.ndarray = field(init=False, repr=False, compare=False)
    J: np.ndarray = field(init=False, repr=False, compare=False)
    M_v: np.ndarray = field(init=False, repr=False, compare=False)
    J_v: np.ndarray = field(init=False, repr=False, compare=False)
    M_a: np.ndarray = field(init=False, repr=False, compare=False)
    J_a: np.ndarray = field(init=False, repr=False, compare=False)
    M_Ba: np.ndarray = field(init=False, repr=False, compare=False)
    J_Ba: np.ndarray = field(init=False, repr=False, compare=False)
    Mbar_a: np.ndarray = field(init=False, repr=False, compare=False)
    Mbar_a_inv: np.ndarray = field(init=False, repr=False, compare=False)

    # ------------------------------------------------------------------ construction
    def __post_init__(self) -> None:
        self._validate()
        set_ = object.__setattr__
        m_B = self.rho * self.volume
        fineness = self.length / self.diameter
        k1, k2, kp = lamb_factors(fineness)
        # Air-volume inertia of the spheroid about a transverse axis, m_B (L^2 + D^2) / 20.
        I_air = m_B * (self.length**2 + self.diameter**2) / 20.0
        OC = np.array([self.a_x, 0.0, self.a_z])
        J = np.array([[self.J_x, 0.0, -self.J_xz], [0.0, self.J_y, 0.0],
                      [-self.J_xz, 0.0, self.J_z]])
        # Eq. 26 with positive added masses (Eq. 39): M_v = diag(a', b', b').
        M_v = np.diag([k1 * m_B, k2 * m_B, k2 * m_B])
        J_v = np.diag([self.L_pdot, kp * I_air, kp * I_air])
        M_a = self.mass * np.eye(3) + M_v  # Eq. 25
        J_a = J + J_v  # Eq. 25
        # Inertia of the displaced air about O (used only by F_w with omega_w, zero here).
        r2 = (self.diameter / 2.0) ** 2
        J_B = np.diag([m_B * 2 * r2 / 5.0, I_air, I_air])
        M_Ba = m_B * np.eye(3) + M_v
        J_Ba = J_B + J_v
        S_OC = skew(OC)
        # Eq. 24, symmetric by construction (M_a, J_a symmetric and S_OC^T = -S_OC)
        Mbar = np.empty((6, 6))
        Mbar[:3, :3] = M_a
        Mbar[:3, 3:] = -self.mass * S_OC
        Mbar[3:, :3] = self.mass * S_OC
        Mbar[3:, 3:] = J_a
        eig = np.linalg.eigvalsh(Mbar)
        if eig.min() <= 0.0:
            raise ValueError(
                "Mbar_a is not positive definite (smallest eigenvalue "
                f"{eig.min():.3g}): check mass, inertias (J_x, J_y, J_z, J_xz) and a_x, a_z"
            )
        for name, value in [("m", float(self.mass)), ("m_B", m_B), ("fineness", fineness),
                            ("k1", k1), ("k2", k2), ("k_prime", kp), ("OC", OC), ("J", J),
                            ("M_v", M_v), ("J_v", J_v), ("M_a", M_a), ("J_a", J_a),
                            ("M_Ba", M_Ba), ("J_Ba", J_Ba), ("Mbar_a", Mbar),
                            ("Mbar_a_inv", np.linalg.inv(Mbar))]:
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
            set_(self, name, value)

    def _validate(self) -> None:
        def fail(name: str, why: str, cls=ValueError) -> None:
            raise cls(f"AirshipParams.{name} {why}, got {describe(getattr(self, name))}")

        if not isinstance(self.name, str):
            fail("name", "must be a str", InputTypeError)
        for f in dataclasses.fields(self):
            if not f.init or f.name in ("name", "provenance"):
                continue
            v = getattr(self, f.name)
            if f.name == "fin_angles":
                if isinstance(v, (str, bytes, Mapping)) or not isinstance(v, (tuple, list,
                                                                              np.ndarray)):
                    fail(f.name, "must be a sequence of angles (rad)", InputTypeError)
                if len(v) == 0:
                    fail(f.name, "must hold at least one fin angle")
                for i, a in enumerate(v):
                    if not is_real(a):
                        fail(f.name, f"must hold real numbers (entry {i} is {describe(a)})",
                             InputTypeError)
                    if not _finite(a):
                        fail(f.name, f"must hold finite angles (entry {i} is {a!r})")
                continue
            if not is_real(v):
                fail(f.name, "must be a real number", InputTypeError)
            if not _finite(v):
                fail(f.name, "must be finite")
        positive = ["length", "diameter", "volume", "rho", "g", "mass", "J_x", "J_y", "J_z",
                    "fin_area", "fin_lift_slope", "fin_stall_angle", "thrust_max",
                    "tail_thrust_max", "fin_max_deflection", "n_strips"]
        for name in positive:
            if getattr(self, name) <= 0:
                fail(name, "must be > 0")
        if self.C_D0 <= 0:
            fail("C_D0", "must be > 0 (the hull's axial drag: thrust against it bounds the "
                 "holdable wind; AirshipModel(aerodynamics='off') flies without aerodynamics)")
        for name in ["L_pdot", "eta_Cdc", "eta_k", "fin_efficiency", "fin_control_slope",
                     "fin_radius"]:
            if getattr(self, name) < 0:
                fail(name, "must be >= 0")
        if self.length <= self.diameter:
            fail("length", "must exceed the diameter (a prolate hull)")
        if int(self.n_strips) != self.n_strips:
            fail("n_strips", "must be an integer")
        if not self.vectoring_min < self.vectoring_max:
            fail("vectoring_max", "must exceed vectoring_min")
        if not -math.pi <= self.vectoring_min:
            fail("vectoring_min", "must be >= -180 deg")
        if not self.vectoring_max <= math.pi:
            fail("vectoring_max", "must be <= 180 deg")
        if not self.thrust_min < self.thrust_max:
            fail("thrust_min", "must be below thrust_max")
        if self.fin_max_deflection >= math.pi / 2:
            fail("fin_max_deflection", "must be below 90 deg")

    # ------------------------------------------------------------------ loading
    @classmethod
    def as800(cls) -> AirshipParams:
        """The default AS800 parameter set (``airship_gym/data/as800.yaml``)."""
        text = resources.files("airship_gym").joinpath("data/as800.yaml").read_text()
        return cls._from_mapping(_parse_yaml(text, "as800.yaml"), source="as800.yaml")

    @classmethod
    def from_file(cls, path: str | Path) -> AirshipParams:
        """Load a parameter file in the layout of ``airship_gym/data/as800.yaml``.

        Each entry is ``key: {value: ..., unit: ..., tag: ..., note: ...}`` inside its group
        (or a bare number); ``mass: neutral`` means ``rho * volume``. Values are real numbers
        (``true``, strings and lists where a number belongs are refused; a number written
        ``2e-2``, which YAML 1.1 reads as a string, is read as the number it spells); angles
        are in degrees.

        Raises
        ------
        FileNotFoundError
            If there is no file at ``path``.
        ValueError
            For a file that is not valid YAML (truncated, say: the message gives the line),
            missing, unknown or invalid entries; every message starts with the file's name
            and names the entry (``group.key``). ``TypeError`` (also a ``ValueError``) for an
            entry of the wrong type.
        """
        if not isinstance(path, (str, os.PathLike)):
            raise InputTypeError(f"path must be a str or os.PathLike, got {describe(path)}")
        path = Path(path)
        if path.is_dir():
            raise ValueError(f"path {str(path)!r} is a folder, not a parameter file")
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError as exc:
            raise ValueError(f"{path.name}: not a text (UTF-8) parameter file ({exc.reason} at "
                             f"byte {exc.start})") from None
        return cls._from_mapping(_parse_yaml(text, path.name), source=str(path.name))

    @classmethod
    def _from_mapping(cls, data: Any, source: str) -> AirshipParams:
        if not isinstance(data, Mapping):
            raise ValueError(f"{source}: expected a mapping of parameter groups, got "
                             f"{describe(data)}")
        init_names = {f.name for f in dataclasses.fields(cls) if f.init} - {"provenance"}
        name = data.get("name", source)
        if not isinstance(name, str):
            raise InputTypeError(f"{source}: name must be a str, got {describe(name)}")
        kwargs: dict[str, Any] = {"name": name}
        provenance: dict[str, tuple] = {}
        where: dict[str, str] = {}
        for group, entries in data.items():
            if group == "name" or group in NON_PARAMETER_GROUPS:
                continue
            if not isinstance(entries, Mapping):
                raise ValueError(f"{source}: group {group!r} must be a mapping, got "
                                 f"{describe(entries)}")
            prefix = _GROUP_PREFIX.get(group, "")
            for key, entry in entries.items():
                field_name = prefix + str(key)
                label = f"{source}: {group}.{key}"
                if field_name not in init_names:
                    raise ValueError(f"{source}: unknown parameter {group}.{key}")
                if isinstance(entry, Mapping):
                    if "value" not in entry:
                        raise ValueError(f"{label} has no 'value'")
                    value = entry["value"]
                    provenance[field_name] = (entry.get("unit", ""), entry.get("tag", ""),
                                              entry.get("note", ""))
                else:
                    value = entry
                if value is None:
                    raise ValueError(f"{label} is empty")
                where[field_name] = f"{group}.{key}"
                kwargs[field_name] = _file_value(field_name, value, label)
        for field_name, default in _OPTIONAL_FIELDS.items():
            kwargs.setdefault(field_name, default)
        missing = init_names - set(kwargs)
        if missing:
            raise ValueError(f"{source}: missing parameters {sorted(missing)}")
        if kwargs["mass"] == "neutral":
            kwargs["mass"] = kwargs["rho"] * kwargs["volume"]
        try:
            return cls(provenance=provenance, **kwargs)
        except ValueError as exc:  # name the file and the entry beside the field
            msg = str(exc)
            for field_name, entry in where.items():
                tag = f"AirshipParams.{field_name} "
                if msg.startswith(tag):
                    msg = f"{entry} ({tag.strip()}) " + msg[len(tag):]
                    break
            raise type(exc)(f"{source}: {msg}") from None

    # ------------------------------------------------------------------ variants
    def replace(self, **changes: Any) -> AirshipParams:
        """A copy with some input fields changed (derived quantities recomputed)."""
        return dataclasses.replace(self, **changes)

    def with_heaviness(self, heaviness: float) -> AirshipParams:
        """A copy with ``mass = (1 + heaviness) * m_B`` (0 = neutral buoyancy)."""
        return self.replace(mass=(1.0 + heaviness) * self.rho * self.volume)

    def with_actuator_limits(self, name: str | None) -> AirshipParams:
        """A copy with the actuator limits of the data file's named variant ``name`` (group
        ``actuator_limits`` of ``airship_gym/data/as800.yaml``; :func:`actuator_limit_variants`
        lists them); None returns ``self``. A variant's ``thrust_min: -thrust_max`` is this
        airship's own maximum, negated. Applying a variant twice gives the same airship.

        Raises
        ------
        ValueError
            For an unknown name (the message lists the known ones).
        TypeError
            For a name that is not a str or None.
        """
        if name is None:
            return self
        variants = actuator_limit_variants()
        if not isinstance(name, str):
            raise InputTypeError(f"actuator_limits must be None or one of {sorted(variants)}, "
                                 f"got {describe(name)}")
        if name not in variants:
            raise ValueError(f"actuator_limits must be None or one of {sorted(variants)}, got "
                             f"{name!r}")
        variant = variants[name]
        changes: dict[str, Any] = {}
        for key, value in variant["limits"].items():
            changes[key] = -self.thrust_max if value == "-thrust_max" else value
        suffix = f" ({name} actuator limits)"
        if not self.name.endswith(suffix):
            changes["name"] = self.name + suffix
        changes["provenance"] = {**self.provenance, **variant["provenance"]}
        return self.replace(**changes)

    def actuator_limits(self) -> dict[str, float]:
        """The actuator limits (:data:`ACTUATOR_LIMIT_FIELDS`), SI units (N, rad)."""
        return {k: float(getattr(self, k)) for k in ACTUATOR_LIMIT_FIELDS}

    @property
    def heaviness(self) -> float:
        """``(m - m_B) / m_B``: positive for a heavy airship."""
        return (self.m - self.m_B) / self.m_B

    def table(self) -> list[tuple[str, Any, str, str, str]]:
        """Rows ``(field, value, unit, tag, note)`` of every input value (angles in deg,
        rounded to 1e-6 deg: the degrees of the data file read back without float noise)."""
        rows = []
        for f in dataclasses.fields(self):
            if not f.init or f.name in ("name", "provenance"):
                continue
            v = getattr(self, f.name)
            unit, tag, note = self.provenance.get(f.name, ("", "", ""))
            if f.name in _DEGREE_FIELDS:
                v = (tuple(round(math.degrees(a), 6) for a in v) if isinstance(v, tuple)
                     else round(math.degrees(v), 6))
            rows.append((f.name, v, unit, tag, note))
        return rows
