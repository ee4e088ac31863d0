"""Parameter loading, derived matrices and validation."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

import airship_gym as ag
from airship_gym import AirshipModel, AirshipParams

P0 = AirshipParams.as800()


def test_default_set_is_neutrally_buoyant_with_paper_geometry():
    assert P0.m == P0.m_B == pytest.approx(1.225 * 24.0)
    assert (P0.length, P0.diameter, P0.volume) == (9.0, 2.25, 24.0)
    np.testing.assert_array_equal(P0.OC, [0.0, 0.0, 0.6])
    assert P0.heaviness == 0.0


def test_generalized_mass_matrix_is_eq45():
    p = P0.replace(a_x=0.2, J_xz=3.0)
    m, ax, az = p.m, p.a_x, p.a_z
    a, b = p.M_v[0, 0], p.M_v[1, 1]
    Jp, Jq, Jr = p.J_x + p.L_pdot, p.J_y + p.J_v[1, 1], p.J_z + p.J_v[2, 2]
    eq45 = np.array([
        [m + a, 0, 0, 0, m * az, 0],
        [0, m + b, 0, -m * az, 0, m * ax],
        [0, 0, m + b, 0, -m * ax, 0],
        [0, -m * az, 0, Jp, 0, -p.J_xz],
        [m * az, 0, -m * ax, 0, Jq, 0],
        [0, m * ax, 0, -p.J_xz, 0, Jr],
    ])
    np.testing.assert_allclose(p.Mbar_a, eq45, rtol=1e-14)
    np.testing.assert_allclose(p.Mbar_a @ p.Mbar_a_inv, np.eye(6), atol=1e-12)
    assert AirshipModel(p).mass_matrix is p.Mbar_a


def test_added_inertia_is_k_prime_times_air_inertia():
    i_air = P0.m_B * (9.0**2 + 2.25**2) / 20
    assert i_air == pytest.approx(126.5, abs=0.05)
    assert P0.J_v[1, 1] == P0.J_v[2, 2] == pytest.approx(P0.k_prime * i_air)
    assert P0.J_v[1, 1] == pytest.approx(76.9, abs=0.05)


def test_every_input_value_has_a_provenance_tag():
    rows = P0.table()
    assert len(rows) > 30
    for name, _, unit, tag, note in rows:
        assert tag in {"P", "D", "E"}, name
        assert note, name
    assert dict((r[0], r[1]) for r in rows)["fin_angles"] == (45.0, 135.0, 225.0, 315.0)


@pytest.mark.parametrize("field, value, match", [
    ("mass", -1.0, "mass must be > 0"),
    ("volume", 0.0, "volume must be > 0"),
    ("J_y", float("nan"), "J_y must be finite"),
    ("J_x", -3.0, "J_x must be > 0"),
    ("rho", "heavy", "rho must be a real number"),
])
def test_invalid_values_raise_naming_the_field(field, value, match):
    with pytest.raises(ValueError, match=match):
        P0.replace(**{field: value})


def test_non_positive_definite_mass_matrix_is_rejected():
    # J_x + L_pdot - (m a_z)^2 / (m + b') < 0 for a very low CG and a small roll inertia
    with pytest.raises(ValueError, match="not positive definite"):
        P0.replace(J_x=1.0, a_z=2.0)


def test_user_parameter_file_loads_like_the_default(tmp_path):
    from importlib import resources

    data = yaml.safe_load(resources.files("airship_gym").joinpath("data/as800.yaml").read_text())
    data["name"] = "heavy-low-cg"
    data["mass"]["a_z"]["value"] = 0.8
    data["mass"]["mass"] = 31.0
    data["fins"]["stall_angle"]["value"] = 20.0
    path = tmp_path / "mine.yaml"
    path.write_text(yaml.safe_dump(data))
    p = AirshipParams.from_file(path)
    assert p.name == "heavy-low-cg"
    assert p.a_z == 0.8 and p.m == 31.0
    assert p.fin_stall_angle == pytest.approx(math.radians(20.0))
    assert p.heaviness == pytest.approx(31.0 / 29.4 - 1)

    del data["mass"]["J_x"]
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ValueError, match="missing parameters.*J_x"):
        AirshipParams.from_file(path)
    data["mass"]["J_x"] = {"value": 41.0}
    data["mass"]["J_q"] = 3.0
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ValueError, match="unknown parameter mass.J_q"):
        AirshipParams.from_file(path)


def test_params_are_frozen_and_picklable():
    import dataclasses
    import pickle

    with pytest.raises(dataclasses.FrozenInstanceError):
        P0.mass = 3.0
    with pytest.raises(ValueError):
        P0.Mbar_a[0, 0] = 1.0
    q = pickle.loads(pickle.dumps(P0))
    assert q == P0
    np.testing.assert_array_equal(q.Mbar_a, P0.Mbar_a)


@pytest.mark.parametrize("fineness, k1, k2, kp", [
    # Lamb, Hydrodynamics (6th ed.), Sec. 373, table of the prolate spheroid's inertia
    # coefficients, to its three decimals
    (1.50, 0.305, 0.621, 0.094), (2.99, 0.122, 0.803, 0.465),
    (3.99, 0.082, 0.860, 0.608), (6.01, 0.045, 0.918, 0.764), (9.97, 0.021, 0.960, 0.883),
])
def test_lamb_factors_are_lambs_table(fineness, k1, k2, kp):
    np.testing.assert_allclose(ag.lamb_factors(fineness), (k1, k2, kp), atol=2e-3)


def test_lamb_factors_limits_and_the_as800_added_masses():
    # sphere (L/D -> 1): half the displaced mass on every axis, no
    # rotational added inertia; slender (L/D -> inf): (0, 1, 1)
    np.testing.assert_allclose(ag.lamb_factors(1.0 + 1e-6), (0.5, 0.5, 0.0), atol=1e-5)
    np.testing.assert_allclose(ag.lamb_factors(1e5), (0.0, 1.0, 1.0), atol=1e-4)
    p = ag.AirshipParams.as800()
    k1, k2, kp = ag.lamb_factors(p.length / p.diameter)
    m_B = p.rho * p.volume
    np.testing.assert_allclose(np.diag(p.M_v), np.array([k1, k2, k2]) * m_B, rtol=1e-12)
    i_air = m_B * (p.length ** 2 + p.diameter ** 2) / 20.0
    np.testing.assert_allclose(np.diag(p.J_v)[1:], [kp * i_air, kp * i_air], rtol=1e-12)


def test_the_displaced_air_has_the_inertia_of_a_solid_spheroid_of_air():
    """``J_Ba = J_B + J_v``, ``J_B`` the displaced air's inertia about the CV: a solid prolate
    spheroid of mass ``m_B = rho Vol`` (29.4 kg for the AS800), ``2/5 m_B (D/2)^2`` about its
    axis (14.88375 kg m^2) and ``m_B (L^2 + D^2) / 20`` about a transverse one (126.511875 kg
    m^2), with the added inertias on top; ``M_Ba = m_B I + M_v``."""
    p = P0
    m_B = p.rho * p.volume
    assert m_B == pytest.approx(29.4, rel=1e-12)
    axial = 0.4 * m_B * (p.diameter / 2.0) ** 2
    transverse = m_B * (p.length ** 2 + p.diameter ** 2) / 20.0
    assert (axial, transverse) == pytest.approx((14.88375, 126.511875), rel=1e-12)
    np.testing.assert_allclose(p.J_Ba, np.diag([axial, transverse, transverse]) + p.J_v,
                               rtol=1e-14, atol=0)
    np.testing.assert_allclose(p.M_Ba, m_B * np.eye(3) + p.M_v, rtol=1e-14, atol=0)
