"""Wind models the simulator queries: constant wind, Dryden turbulence and discrete gusts.

The dynamics take the wind as a velocity constant in NED over one step (Eq. 36-37); the models
here give that velocity as a function of time. :class:`DrydenTurbulence` is the MIL-F-8785C
low-altitude Dryden field carried past the station by the mean wind (Taylor's frozen field),
discretized exactly; :class:`Gust` is the 1-cosine discrete gust defined in time. The compiled
kernels (:func:`turbulence_init`, :func:`turbulence_step`, :func:`turbulence_velocity`,
:func:`gust_velocity`) work on packed float64 vectors so that compiled environment steps can call
them; the classes build and validate those vectors. See ``docs/wind.md``.
"""

from __future__ import annotations

import inspect
import math
import numbers

import numpy as np
from numba import njit

from ..util.validation import as_finite_array

__all__ = [
    "FT",
    "GUST_SIZE",
    "TURB_COEF_SIZE",
    "TURB_NOISE",
    "TURB_STATES",
    "Z0_FT",
    "ConstantWind",
    "DrydenTurbulence",
    "Gust",
    "GustDistribution",
    "NoWind",
    "dryden_low_altitude",
    "gust_factor_at",
    "gust_velocity",
    "gusts_from_spec",
    "turbulence_from_spec",
    "turbulence_advance_at",
    "turbulence_init",
    "turbulence_step",
    "turbulence_velocity",
    "turbulence_velocity_at",
    "w20_from_mean_wind",
]


class ConstantWind:
    """A wind constant in the NED frame.

    Parameters
    ----------
    velocity_ned : array_like (3,)
        Wind velocity (m/s) in NED: ``(V_N, V_E, V_D)``; the air *moves towards* this direction
        (a wind "from the north" at 3 m/s is ``(-3, 0, 0)``).
    """

    def __init__(self, velocity_ned=(0.0, 0.0, 0.0)) -> None:
        v = as_finite_array(velocity_ned, "velocity_ned", 3, allow_batch=False).copy()
        v.setflags(write=False)
        self._v = v

    @classmethod
    def from_speed_direction(cls, speed: float, from_deg: float, vertical: float = 0.0):
        """Wind of horizontal ``speed`` (m/s) blowing *from* compass bearing ``from_deg``."""
        b = np.radians(from_deg)
        return cls((-speed * np.cos(b), -speed * np.sin(b), vertical))

    def velocity_ned(self, t: float = 0.0, position_ned=None) -> np.ndarray:
        """Wind velocity at time ``t`` and position (ignored: constant), (3,) m/s."""
        return self._v

    def __repr__(self) -> str:
        return f"ConstantWind({self._v.tolist()})"


class NoWind(ConstantWind):
    """Still air."""

    def __init__(self) -> None:
        super().__init__((0.0, 0.0, 0.0))

    def __repr__(self) -> str:
        return "NoWind()"


# ---------------------------------------------------------------------------------------------
# Constants and packed layouts
# ---------------------------------------------------------------------------------------------

#: One foot in metres (the handbook relations are written in feet).
FT = 0.3048
#: Roughness length of the handbook's logarithmic mean-wind profile, ft (MIL-F-8785C 3.7.3.2,
#: Category C flight phases: terminal flight near the ground).
Z0_FT = 0.15
#: Altitude range (ft) of the low-altitude relations; altitudes outside are clamped into it.
H_MIN_FT = 10.0
H_MAX_FT = 1000.0
#: Horizontal mean wind (m/s) at or below which the air counts as calm (u axis north).
CALM_SPEED = 1e-9

#: Filter states: ``s[0]`` the u velocity (m/s); ``s[1:3]`` the v filter, ``s[3:5]`` the w
#: filter (normalized states of unit-order variance; the output row carries sigma).
TURB_STATES = 5
#: Unit normals consumed per step, and by :func:`turbulence_init`: ``n[0]`` drives u,
#: ``n[1:3]`` v, ``n[3:5]`` w.
TURB_NOISE = 5

# Packed coefficient vector (float64, TURB_COEF_SIZE), built by DrydenTurbulence.coefficients:
C_U_PHI = 0      # e^{-dt/tau_u}
C_U_Q = 1        # sigma_u sqrt(1 - e^{-2 dt/tau_u})   (std of the u step noise)
C_U_P = 2        # sigma_u                             (stationary std of u)
C_V = 3          # start of the v block (12 entries), see the offsets below
C_W = 15         # start of the w block (12 entries)
C_COS = 27       # cos(psi), psi the azimuth the mean wind blows towards
C_SIN = 28       # sin(psi)
C_DT = 29        # the step dt the coefficients were built for, s (informative)
TURB_COEF_SIZE = 30
# Offsets inside a second-order block (v or w):
B_PHI = 0        # Phi, 2x2 row-major: phi11, phi12, phi21, phi22
B_LQ = 4         # lower Cholesky factor of the step-noise covariance Qd: l11, l21, l22
B_LP = 7         # lower Cholesky factor of the stationary covariance P: l11, l21, l22
B_C = 10         # output row C: c1, c2 (m/s per unit state; includes sigma)
BLOCK_SIZE = 12

#: Packed gust: amplitude vector NED (3, m/s), start time (s), rise time (s), hold time (s).
GUST_SIZE = 6


# ---------------------------------------------------------------------------------------------
# Input checks
# ---------------------------------------------------------------------------------------------

def _scalar(value, name: str, *, low=None, low_open=False, allow_inf=False) -> float:
    """``value`` as a float; TypeError for a non-number, ValueError for NaN/inf or out of range."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {value!r} ({type(value).__name__})")
    x = float(value)
    if math.isnan(x) or (math.isinf(x) and not (allow_inf and x > 0)):
        allowed = "a finite number or +inf" if allow_inf else "a finite number"
        raise ValueError(f"{name} must be {allowed}, got {value!r}")
    if low is not None and (x <= low if low_open else x < low):
        rel = ">" if low_open else ">="
        raise ValueError(f"{name} must be {rel} {low}, got {value!r}")
    return x


def _vector(value, name: str, n: int) -> np.ndarray:
    """``value`` as a float64 array (n,); TypeError for non-numbers, ValueError otherwise."""
    if isinstance(value, (str, bytes, dict)) or value is None:
        raise TypeError(f"{name} must be an array of {n} numbers, got {value!r}")
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be an array of {n} numbers, got {value!r}") from exc
    if arr.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got shape {arr.shape}: {value!r}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (no NaN or inf), got {value!r}")
    return arr


def _range(value, name: str, *, low=0.0, low_open=False, allow_inf=False) -> tuple:
    """A (low, high) pair, or one number meaning (x, x); each bound checked like :func:`_scalar`."""
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        value = (value, value)
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
        raise TypeError(f"{name} must be a (low, high) pair of numbers, got {value!r}")
    if len(value) != 2:
        raise ValueError(f"{name} must be a (low, high) pair, got {value!r}")
    lo = _scalar(value[0], f"{name}[0]", low=low, low_open=low_open, allow_inf=allow_inf)
    hi = _scalar(value[1], f"{name}[1]", low=low, low_open=low_open, allow_inf=allow_inf)
    if lo > hi:
        raise ValueError(f"{name} must have low <= high, got {value!r}")
    if math.isinf(hi) and not math.isinf(lo):
        raise ValueError(f"{name} may be infinite only as (inf, inf) (hold for ever), "
                         f"got {value!r}")
    return (lo, hi)


# ---------------------------------------------------------------------------------------------
# Handbook relations
# ---------------------------------------------------------------------------------------------

def _clamped_ft(altitude: float) -> float:
    return min(max(altitude / FT, H_MIN_FT), H_MAX_FT)


def dryden_low_altitude(w20: float, altitude: float) -> tuple[np.ndarray, np.ndarray]:
    """Dryden intensities and scale lengths at low altitude (MIL-F-8785C 3.7.3.4).

    With ``h`` the altitude in feet and ``W20`` the mean wind at 20 ft (6 m)::

        sigma_w = 0.1 W20,   sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4
        L_w = h,             L_u = L_v = h / (0.177 + 0.000823 h)^1.2

    Parameters
    ----------
    w20 : float
        Mean wind speed at 20 ft (6.096 m) above ground, m/s, >= 0.
    altitude : float
        Height above ground, m, > 0. The relations hold for 10 ft <= h <= 1000 ft (3.05 m to
        304.8 m); an altitude outside is clamped into that range (the values at the nearer end).

    Returns
    -------
    sigma : ndarray (3,)
        RMS intensities (u, v, w), m/s.
    scale_lengths : ndarray (3,)
        Scale lengths (L_u, L_v, L_w), m.
    """
    w20 = _scalar(w20, "w20", low=0.0)
    altitude = _scalar(altitude, "altitude", low=0.0, low_open=True)
    sigma_u, sigma_w, L_u, L_w = _handbook(w20, _clamped_ft(altitude))
    return np.array([sigma_u, sigma_u, sigma_w]), np.array([L_u, L_u, L_w])


def _handbook(w20: float, h: float) -> tuple[float, float, float, float]:
    """``(sigma_u, sigma_w, L_u, L_w)`` (m/s, m) of :func:`dryden_low_altitude` for W20 (m/s)
    and the clamped altitude ``h`` (ft); unchecked (the one place the relations are
    evaluated)."""
    d = 0.177 + 0.000823 * h
    sigma_w = 0.1 * w20
    sigma_u = sigma_w / d ** 0.4
    return sigma_u, sigma_w, h / d ** 1.2 * FT, h * FT


def w20_from_mean_wind(speed: float, altitude: float) -> float:
    """W20 (m/s) from the mean wind ``speed`` (m/s) at ``altitude`` (m), logarithmic profile.

    MIL-F-8785C 3.7.3.2: ``W_h = W20 ln(h / z0) / ln(20 ft / z0)``, z0 = 0.15 ft (Category C),
    inverted; ``h`` is clamped into 10-1000 ft like :func:`dryden_low_altitude`.
    """
    speed = _scalar(speed, "speed", low=0.0)
    altitude = _scalar(altitude, "altitude", low=0.0, low_open=True)
    return _w20(speed, _clamped_ft(altitude))


def _w20(speed: float, h: float) -> float:
    """:func:`w20_from_mean_wind` for the clamped altitude ``h`` (ft), unchecked."""
    return speed * math.log(20.0 / Z0_FT) / math.log(h / Z0_FT)


# ---------------------------------------------------------------------------------------------
# Compiled kernels
# ---------------------------------------------------------------------------------------------

@njit(cache=True, nogil=True)
def _block_init(s, i, coef, b, n1, n2):
    l11 = coef[b + B_LP]
    l21 = coef[b + B_LP + 1]
    l22 = coef[b + B_LP + 2]
    s[i] = l11 * n1
    s[i + 1] = l21 * n1 + l22 * n2


@njit(cache=True, nogil=True)
def _block_step(s, i, coef, b, n1, n2):
    x1 = s[i]
    x2 = s[i + 1]
    s[i] = coef[b] * x1 + coef[b + 1] * x2 + coef[b + B_LQ] * n1
    s[i + 1] = (coef[b + 2] * x1 + coef[b + 3] * x2
                + coef[b + B_LQ + 1] * n1 + coef[b + B_LQ + 2] * n2)


@njit(cache=True, nogil=True)
def turbulence_velocity_at(S, i, K, j):
    """NED turbulence velocity ``(N, E, D)`` of the state ``S[i:i + TURB_STATES]`` with the
    coefficients ``K[j:j + TURB_COEF_SIZE]`` (offsets into any arrays, possibly the same one:
    the compiled step keeps both in the airship's row).

    ``(u, v, w)`` in wind axes is ``(s[0], C_v s[1:3], C_w s[3:5])``; NED is that turned by the
    wind azimuth psi: ``N = cos psi u - sin psi v``, ``E = sin psi u + cos psi v``, ``D = w``.
    """
    u = S[i]
    v = K[j + C_V + B_C] * S[i + 1] + K[j + C_V + B_C + 1] * S[i + 2]
    w = K[j + C_W + B_C] * S[i + 3] + K[j + C_W + B_C + 1] * S[i + 4]
    c = K[j + C_COS]
    sn = K[j + C_SIN]
    return c * u - sn * v, sn * u + c * v, w


@njit(cache=True, nogil=True)
def turbulence_advance_at(S, i, K, j, n0, n1, n2, n3, n4):
    """Advance the state ``S[i:i + TURB_STATES]`` one step (exact discretization) with the
    coefficients ``K[j:j + TURB_COEF_SIZE]`` and the unit normals ``n0`` (u), ``n1, n2`` (v),
    ``n3, n4`` (w)."""
    S[i] = K[j + C_U_PHI] * S[i] + K[j + C_U_Q] * n0
    _block_step(S, i + 1, K, j + C_V, n1, n2)
    _block_step(S, i + 3, K, j + C_W, n3, n4)


@njit(cache=True, nogil=True)
def turbulence_velocity(s, coef, out):
    """NED turbulence velocity (3,) of state ``s`` into ``out`` (no update, mean not included;
    see :func:`turbulence_velocity_at`)."""
    out[0], out[1], out[2] = turbulence_velocity_at(s, 0, coef, 0)


@njit(cache=True, nogil=True)
def turbulence_init(s, coef, noise):
    """Set ``s`` (TURB_STATES,) to a draw of the stationary distribution from ``noise`` (5,)."""
    s[0] = coef[C_U_P] * noise[0]
    _block_init(s, 1, coef, C_V, noise[1], noise[2])
    _block_init(s, 3, coef, C_W, noise[3], noise[4])


@njit(cache=True, nogil=True)
def turbulence_step(s, coef, noise, out):
    """Advance ``s`` one step (exact discretization) and write its NED velocity (3,) to ``out``.

    ``noise`` (TURB_NOISE,) holds unit normals; ``out`` receives the turbulence velocity of the
    new state, without the mean wind (:func:`turbulence_advance_at`,
    :func:`turbulence_velocity_at`).
    """
    turbulence_advance_at(s, 0, coef, 0, noise[0], noise[1], noise[2], noise[3], noise[4])
    turbulence_velocity(s, coef, out)


@njit(cache=True, nogil=True)
def _turbulence_run(s, coef, noise, out, start):
    """Fill ``out[start:]`` (rows of 3): row ``k`` uses ``noise[k]``; row 0 initializes."""
    for k in range(start, out.shape[0]):
        if k == 0:
            turbulence_init(s, coef, noise[0])
            turbulence_velocity(s, coef, out[0])
        else:
            turbulence_step(s, coef, noise[k], out[k])


@njit(cache=True, nogil=True)
def gust_factor_at(G, j, t):
    """Shape factor ``f`` (0 to 1) at time ``t`` (s) of the gust packed in
    ``G[j:j + GUST_SIZE]`` (an offset into any array: the compiled step keeps it in the
    airship's row); the gust velocity is ``f`` times the packed peak vector.

    ``f = (1 - cos(pi tau / t_rise)) / 2`` for ``0 <= tau < t_rise`` (``tau = t - t0``), 1 for
    the hold time after it, then the mirror image of the rise, 0 before and after.
    """
    tau = t - G[j + 3]
    if not tau > 0.0:
        return 0.0
    tr = G[j + 4]
    th = G[j + 5]
    if tau < tr:
        return 0.5 * (1.0 - math.cos(math.pi * tau / tr))
    if tau <= tr + th:
        return 1.0
    if tau < 2.0 * tr + th:
        return 0.5 * (1.0 - math.cos(math.pi * (tau - th) / tr))
    return 0.0


@njit(cache=True, nogil=True)
def gust_velocity(g, t, out):
    """Add the gust packed in ``g`` (GUST_SIZE,) at time ``t`` (s) into ``out`` (3,):
    ``out += f g[0:3]`` with the shape factor ``f`` of :func:`gust_factor_at` (nothing is
    added where ``f`` is 0)."""
    f = gust_factor_at(g, 0, t)
    if f != 0.0:
        out[0] += f * g[0]
        out[1] += f * g[1]
        out[2] += f * g[2]


# ---------------------------------------------------------------------------------------------
# Dryden turbulence
# ---------------------------------------------------------------------------------------------

def _second_order_block(sigma: float, T: float, dt: float) -> np.ndarray:
    """Packed v/w block: Phi, chol(Qd), chol(P), C of the Dryden second-order shaping filter.

    Realization (two first-order lags in cascade, driven by white noise n of intensity pi):
    ``T x1' = -x1 + sqrt(2 T / pi) n``, ``T x2' = -x2 + x1``, ``y = sigma (sqrt(3/2) x1 +
    (1 - sqrt(3)) / sqrt(2) x2)``, whose transfer function from n to y is
    ``sigma sqrt(T / pi) (1 + sqrt(3) T s) / (1 + T s)^2`` (``T = L / V``), the handbook filter.
    Computed by the compiled :func:`_block_into`.
    """
    out = np.empty(BLOCK_SIZE)
    _block_into(out, 0, float(sigma), float(T), float(dt))
    return out


@njit(cache=True, nogil=True)
def _chol2_into(out, off, q11, q21, q22):
    """Lower Cholesky factor (l11, l21, l22) of the 2x2 positive semi-definite matrix
    ``[[q11, q21], [q21, q22]]`` into ``out[off:off + 3]``; written out so that a nearly
    singular Qd (dt much shorter than T) gives l22 = 0 rather than an error from round-off."""
    l11 = math.sqrt(max(q11, 0.0))
    l21 = q21 / l11 if l11 > 0.0 else 0.0
    out[off] = l11
    out[off + 1] = l21
    out[off + 2] = math.sqrt(max(q22 - l21 * l21, 0.0))


@njit(cache=True, nogil=True)
def _block_into(out, off, sigma, T, dt):
    """The packed v/w block of :func:`_second_order_block` into ``out[off:off + BLOCK_SIZE]``.

    Closed forms (an episode builds its coefficients at every reset: scipy's expm and Lyapunov
    solver took 1.2 ms, these take well under a microsecond). With x = t / T, a = dt / T:
    Phi = e^{-a} [[1, 0], [a, 1]]; Qd = 2 int_0^a e^{-2x} [[1, x], [x, x^2]] dx;
    P = lim_{a -> inf} Qd = [[1, 1/2], [1/2, 1/2]]. The scipy forms (Van Loan's block
    exponential, the Lyapunov equation) are the tests' independent check.
    """
    a = dt / T
    e = math.exp(-a)
    out[off + B_PHI] = e
    out[off + B_PHI + 1] = 0.0
    out[off + B_PHI + 2] = a * e
    out[off + B_PHI + 3] = e
    q11 = -math.expm1(-2.0 * a)
    if a < 0.05:  # series of the two integrals, free of cancellation for short steps
        i1 = 0.0
        i2 = 0.0
        term = 1.0  # (-2)^k / k!
        ak = a * a  # a^(k + 2)
        for k in range(16):
            i1 += term * ak / (k + 2)
            i2 += term * ak * a / (k + 3)
            term *= -2.0 / (k + 1)
            ak *= a
    else:
        E2 = math.exp(-2.0 * a)
        i1 = (1.0 - E2 * (2.0 * a + 1.0)) / 4.0
        i2 = (1.0 - E2 * (2.0 * a * a + 2.0 * a + 1.0)) / 4.0
    _chol2_into(out, off + B_LQ, q11, 2.0 * i1, 2.0 * i2)
    _chol2_into(out, off + B_LP, 1.0, 0.5, 0.5)
    out[off + B_C] = sigma * math.sqrt(1.5)
    out[off + B_C + 1] = sigma * (1.0 - math.sqrt(3.0)) / math.sqrt(2.0)


@njit(cache=True, nogil=True)
def _coefficients_into(c, su, sv, sw, Tu, Tv, Tw, cos_psi, sin_psi, dt):
    """The packed coefficients (TURB_COEF_SIZE,) of :meth:`DrydenTurbulence.coefficients`
    into ``c``: intensities (m/s), time constants (s), the azimuth's cosine and sine, ``dt``
    (s)."""
    a = math.exp(-dt / Tu)
    c[C_U_PHI] = a
    c[C_U_Q] = su * math.sqrt(-math.expm1(-2.0 * dt / Tu))
    c[C_U_P] = su
    _block_into(c, C_V, sv, Tv, dt)
    _block_into(c, C_W, sw, Tw, dt)
    c[C_COS] = cos_psi
    c[C_SIN] = sin_psi
    c[C_DT] = dt


def _handbook_coefficients(mean_wind_ned: np.ndarray, scale: float, dt: float,
                           altitude: float = 50.0, min_speed: float = 0.5) -> np.ndarray | None:
    """``turbulence_from_spec(scale, mean_wind_ned).coefficients(dt)`` without building the
    turbulence object (the reset path of the environments), to the bit; None for
    ``scale == 0``.

    The arguments are not checked: the environments pass their validated configuration and
    options (a float64 wind (3,), a scale >= 0, dt > 0).
    """
    if scale == 0.0:
        return None
    speed = math.hypot(mean_wind_ned[0], mean_wind_ned[1])
    h = _clamped_ft(altitude)
    su, sw, Lu, Lw = _handbook(_w20(speed, h), h)
    if scale != 1.0:
        su, sw = scale * su, scale * sw
    V = max(speed, min_speed)
    az = math.atan2(mean_wind_ned[1], mean_wind_ned[0]) if speed > CALM_SPEED else 0.0
    c = np.empty(TURB_COEF_SIZE)
    _coefficients_into(c, su, su, sw, Lu / V, Lu / V, Lw / V, math.cos(az), math.sin(az),
                       float(dt))
    return c


class DrydenTurbulence:
    """MIL-F-8785C low-altitude Dryden turbulence carried past the station by the mean wind.

    The airship holds a point; the turbulence is Taylor's frozen field advected by the mean wind,
    so the carrying speed of the handbook's time-domain filters is the horizontal mean wind
    speed ``V = max(|W_h|, min_speed)`` (not the airship's airspeed, which is near zero).

    Parameters
    ----------
    mean_wind_ned : array_like (3,)
        Mean wind at the station, NED, m/s (where the air moves to).
    altitude : float
        Height of the station above ground, m (> 0); sets the handbook values.
    sigma : float or array_like (3,), optional
        RMS intensities (u, v, w), m/s, >= 0. None: the handbook values for this wind and
        altitude (:func:`dryden_low_altitude` at ``w20``).
    scale_lengths : array_like (3,), optional
        Scale lengths (L_u, L_v, L_w), m, > 0. None: the handbook values at ``altitude``.
    seed : int, optional
        Seed of ``numpy.random.default_rng`` for :meth:`series` and :meth:`velocity_ned`. None
        draws one from the operating system once, at construction (kept in :attr:`seed`).
    w20 : float, optional
        Mean wind at 20 ft, m/s. None: from the horizontal mean wind at ``altitude`` by the
        handbook's logarithmic profile (:func:`w20_from_mean_wind`).
    min_speed : float
        Floor on the carrying speed, m/s (> 0). Only matters when ``sigma`` is given in calm air
        or near it: the handbook intensities vanish with the wind.
    sample_dt : float
        Sample-and-hold period of :meth:`velocity_ned`, s (> 0).

    Attributes
    ----------
    mean_wind_ned, altitude, w20, sigma, scale_lengths, carrying_speed, seed, sample_dt
        As above (arrays are read-only); ``carrying_speed`` is V, m/s.
    time_constants : ndarray (3,)
        ``L / V`` per axis, s.
    azimuth : float
        Direction the horizontal mean wind blows towards, rad from north (0 in calm air).

    Notes
    -----
    Axes: u along the horizontal mean wind, v across it, to the right of the direction it blows
    towards, w down; in calm air (horizontal mean below 1e-9 m/s) u points north.
    """

    def __init__(self, mean_wind_ned, altitude=50.0, sigma=None, scale_lengths=None, seed=None,
                 w20=None, min_speed=0.5, sample_dt=0.1) -> None:
        mean = _vector(mean_wind_ned, "mean_wind_ned", 3)
        self.altitude = _scalar(altitude, "altitude", low=0.0, low_open=True)
        self.min_speed = _scalar(min_speed, "min_speed", low=0.0, low_open=True)
        self.sample_dt = _scalar(sample_dt, "sample_dt", low=0.0, low_open=True)
        speed = math.hypot(mean[0], mean[1])
        if w20 is None:
            self.w20 = w20_from_mean_wind(speed, self.altitude)
        else:
            self.w20 = _scalar(w20, "w20", low=0.0)
        hb_sigma, hb_L = dryden_low_altitude(self.w20, self.altitude)
        if sigma is None:
            sig = hb_sigma
        elif isinstance(sigma, numbers.Real) and not isinstance(sigma, bool):
            sig = np.full(3, _scalar(sigma, "sigma", low=0.0))
        else:
            sig = _vector(sigma, "sigma", 3)
            if np.any(sig < 0):
                raise ValueError(f"sigma must be >= 0 on every axis, got {sigma!r}")
        if scale_lengths is None:
            L = hb_L
        else:
            L = _vector(scale_lengths, "scale_lengths", 3)
            if np.any(L <= 0):
                raise ValueError(f"scale_lengths must be > 0 m on every axis, got "
                                 f"{scale_lengths!r}")
        if seed is None:
            seed = int(np.random.SeedSequence().entropy)
        elif isinstance(seed, bool) or not isinstance(seed, numbers.Integral):
            raise TypeError(f"seed must be a non-negative int or None, got {seed!r}")
        elif seed < 0:
            raise ValueError(f"seed must be a non-negative int or None, got {seed!r}")
        self.seed = int(seed)
        self.carrying_speed = max(speed, self.min_speed)
        self.azimuth = math.atan2(mean[1], mean[0]) if speed > CALM_SPEED else 0.0
        for a in (mean, sig, L):
            a.setflags(write=False)
        self.mean_wind_ned, self.sigma, self.scale_lengths = mean, sig, L
        tc = L / self.carrying_speed
        tc.setflags(write=False)
        self.time_constants = tc
        self._coef_cache: dict[float, np.ndarray] = {}
        self._cache = np.empty((0, 3))       # velocity_ned samples (turbulence only)
        self._rng = None
        self._state = np.zeros(TURB_STATES)

    def __repr__(self) -> str:
        return (f"DrydenTurbulence(mean_wind_ned={self.mean_wind_ned.tolist()}, "
                f"altitude={self.altitude}, sigma={self.sigma.tolist()}, "
                f"scale_lengths={self.scale_lengths.tolist()}, seed={self.seed})")

    def coefficients(self, dt: float) -> np.ndarray:
        """Packed coefficients (TURB_COEF_SIZE,) of the exact discretization at step ``dt`` (s).

        Layout (see ``docs/wind.md``): ``[0]`` e^{-dt/tau_u}, ``[1]`` sigma_u sqrt(1 -
        e^{-2 dt/tau_u}), ``[2]`` sigma_u; ``[3:15]`` the v block and ``[15:27]`` the w block,
        each Phi (2x2 row-major), chol(Qd) (l11, l21, l22), chol(P) (l11, l21, l22), C (2);
        ``[27]`` cos psi, ``[28]`` sin psi, ``[29]`` dt.
        """
        dt = _scalar(dt, "dt", low=0.0, low_open=True)
        cached = self._coef_cache.get(dt)
        if cached is not None:
            return cached.copy()
        sig, T = self.sigma.tolist(), self.time_constants.tolist()
        c = np.empty(TURB_COEF_SIZE)
        _coefficients_into(c, sig[0], sig[1], sig[2], T[0], T[1], T[2],
                           math.cos(self.azimuth), math.sin(self.azimuth), dt)
        self._coef_cache[dt] = c
        return c.copy()

    def series(self, n: int, dt: float) -> np.ndarray:
        """``n`` samples (n, 3) of the NED wind, mean included, ``dt`` seconds apart.

        Row 0 is a draw of the stationary distribution (:func:`turbulence_init`), row k the state
        after k steps of :func:`turbulence_step`; the normals are
        ``default_rng(seed).standard_normal((n, TURB_NOISE))``, row k feeding sample k, so a
        shorter series is a prefix of a longer one.
        """
        if isinstance(n, bool) or not isinstance(n, numbers.Integral):
            raise TypeError(f"n must be an int, got {n!r}")
        if n < 0:
            raise ValueError(f"n must be >= 0, got {n!r}")
        coef = self.coefficients(dt)
        noise = np.random.default_rng(self.seed).standard_normal((int(n), TURB_NOISE))
        out = np.empty((int(n), 3))
        _turbulence_run(np.zeros(TURB_STATES), coef, noise, out, 0)
        return out + self.mean_wind_ned

    def psd(self, omega) -> np.ndarray:
        """One-sided temporal Dryden PSD (len(omega), 3) of u, v, w, (m/s)^2 per (rad/s).

        ``Phi(omega) = Phi(Omega = omega / V) / V``: with ``T = L / V``,
        ``Phi_u = sigma_u^2 (2 T / pi) / (1 + (T omega)^2)`` and
        ``Phi_v = sigma_v^2 (T / pi) (1 + 3 (T omega)^2) / (1 + (T omega)^2)^2`` (w alike);
        each integrates over ``[0, inf)`` to sigma^2.
        """
        if isinstance(omega, (str, bytes)):
            raise TypeError(f"omega must be numbers (rad/s), got {omega!r}")
        try:
            w = np.atleast_1d(np.asarray(omega, dtype=np.float64))
        except (TypeError, ValueError) as exc:
            raise TypeError(f"omega must be numbers (rad/s), got {omega!r}") from exc
        if w.ndim != 1 or not np.all(np.isfinite(w)) or np.any(w < 0):
            raise ValueError(f"omega must be a 1-D array of finite values >= 0 rad/s, "
                             f"got {omega!r}")
        T, s2 = self.time_constants, self.sigma ** 2
        x2 = (w[:, None] * T) ** 2
        out = np.empty((w.size, 3))
        out[:, 0] = s2[0] * (2.0 * T[0] / math.pi) / (1.0 + x2[:, 0])
        out[:, 1:] = s2[1:] * (T[1:] / math.pi) * (1.0 + 3.0 * x2[:, 1:]) / (1.0 + x2[:, 1:]) ** 2
        return out

    def velocity_ned(self, t: float = 0.0, position_ned=None) -> np.ndarray:
        """Wind (3,) at time ``t`` (s, >= 0): the mean plus the turbulence sample held over
        ``[k sample_dt, (k + 1) sample_dt)``, ``k = floor(t / sample_dt + 1e-9)``.

        The samples are those of ``series(., sample_dt)``; they are generated lazily as ``t``
        grows. ``position_ned`` is ignored (the field is the one passing the station).
        """
        t = _scalar(t, "t", low=0.0)
        k = int(math.floor(t / self.sample_dt + 1e-9))
        if k >= self._cache.shape[0]:
            self._extend(k + 1)
        return self._cache[k] + self.mean_wind_ned

    def _extend(self, n: int) -> None:
        old = self._cache.shape[0]
        new = max(n, 2 * old, 1024)
        if self._rng is None:
            self._rng = np.random.default_rng(self.seed)
        noise = np.empty((new, TURB_NOISE))
        noise[old:] = self._rng.standard_normal((new - old, TURB_NOISE))
        out = np.empty((new, 3))
        out[:old] = self._cache
        _turbulence_run(self._state, self.coefficients(self.sample_dt), noise, out, old)
        self._cache = out


# ---------------------------------------------------------------------------------------------
# Discrete gusts
# ---------------------------------------------------------------------------------------------

class Gust:
    """Discrete 1-cosine gust defined in time.

    ``v(t) = A/2 (1 - cos(pi (t - t0) / t_rise))`` for ``t0 <= t <= t0 + t_rise``, ``A`` for the
    hold time after it, then back to zero over ``t_rise`` along the mirror image of the rise;
    zero before ``t0``. ``A`` is ``amplitude`` times the unit ``direction_ned``.

    Parameters
    ----------
    amplitude : float
        Peak gust speed, m/s, >= 0.
    rise_time : float
        Time from start to peak (and from the end of the hold back to zero), s, > 0.
    direction_ned : array_like (3,)
        Where the gust air moves to, NED (normalized here; the zero vector is refused).
    start_time : float
        t0, s (finite).
    hold_time : float
        Time at the peak, s, >= 0; ``math.inf`` holds for ever (a step to a new wind).
    """

    def __init__(self, amplitude, rise_time, direction_ned, start_time=0.0,
                 hold_time=math.inf) -> None:
        self.amplitude = _scalar(amplitude, "amplitude", low=0.0)
        self.rise_time = _scalar(rise_time, "rise_time", low=0.0, low_open=True)
        d = _vector(direction_ned, "direction_ned", 3)
        if float(np.linalg.norm(d)) == 0.0:
            raise ValueError(f"direction_ned must be a non-zero vector, got {direction_ned!r}")
        self.start_time = _scalar(start_time, "start_time")
        self.hold_time = _scalar(hold_time, "hold_time", low=0.0, allow_inf=True)
        self._packed = _pack_gust(self.amplitude, self.rise_time, d, self.start_time,
                                  self.hold_time)
        d = _unit(d)
        d.setflags(write=False)
        self.direction_ned = d

    @classmethod
    def from_bearing(cls, amplitude, rise_time, from_deg, vertical=0.0, start_time=0.0,
                     hold_time=math.inf) -> Gust:
        """Gust blowing *from* compass bearing ``from_deg`` (like
        :meth:`ConstantWind.from_speed_direction`).

        ``amplitude`` (m/s, >= 0) is the horizontal peak speed and ``vertical`` (m/s, NED: > 0
        down) the vertical peak component; the gust's speed is their hypotenuse.
        """
        amplitude = _scalar(amplitude, "amplitude", low=0.0)
        b = math.radians(_scalar(from_deg, "from_deg"))
        vertical = _scalar(vertical, "vertical")
        peak = np.array([-amplitude * math.cos(b), -amplitude * math.sin(b), vertical])
        speed = float(np.linalg.norm(peak))
        direction = peak if speed > 0 else np.array([-math.cos(b), -math.sin(b), 0.0])
        return cls(speed, rise_time, direction, start_time, hold_time)

    def pack(self) -> np.ndarray:
        """Packed gust (GUST_SIZE,): peak vector NED (m/s), start, rise and hold times (s)."""
        return self._packed.copy()

    def velocity(self, t) -> np.ndarray:
        """Gust velocity NED at time(s) ``t``: (3,) for a scalar, (len(t), 3) for an array."""
        if isinstance(t, (str, bytes)):
            raise TypeError(f"t must be numbers (s), got {t!r}")
        arr = np.asarray(t, dtype=np.float64)
        if arr.ndim > 1 or np.any(np.isnan(arr)):
            raise ValueError(f"t must be a number or a 1-D array without NaN, got {t!r}")
        ts = np.atleast_1d(arr)
        out = np.zeros((ts.size, 3))
        for i in range(ts.size):
            gust_velocity(self._packed, ts[i], out[i])
        return out[0] if arr.ndim == 0 else out

    def velocity_ned(self, t: float = 0.0, position_ned=None) -> np.ndarray:
        """Wind-object protocol: the gust alone at time ``t`` (3,)."""
        return self.velocity(t)

    @property
    def end_time(self) -> float:
        """Time the gust has died out, s (inf if it holds for ever)."""
        return self.start_time + 2.0 * self.rise_time + self.hold_time

    def __eq__(self, other) -> bool:
        """Gusts are equal when they blow the same wind at every time (same packed form)."""
        if not isinstance(other, Gust):
            return NotImplemented
        return bool(np.array_equal(self._packed, other._packed))

    def __hash__(self) -> int:
        return hash(self._packed.tobytes())

    def __repr__(self) -> str:
        return (f"Gust(amplitude={self.amplitude}, rise_time={self.rise_time}, "
                f"direction_ned={self.direction_ned.tolist()}, start_time={self.start_time}, "
                f"hold_time={self.hold_time})")


def _unit(direction) -> np.ndarray:
    d = np.array(direction, dtype=np.float64)
    return d / float(np.linalg.norm(d))


def _pack_gust(amplitude: float, rise_time: float, direction, start_time: float,
               hold_time: float) -> np.ndarray:
    """Packed gust (GUST_SIZE,) of checked values: ``amplitude`` times the unit
    ``direction``, start, rise and hold times (the one place a gust is packed)."""
    g = np.empty(GUST_SIZE)
    g[:3] = amplitude * _unit(direction)
    g[3] = start_time
    g[4] = rise_time
    g[5] = hold_time
    return g


class GustDistribution:
    """Per-episode random gusts.

    A gust happens with probability ``probability``; its amplitude (m/s), rise time (s), start
    time (s) and hold time (s) are uniform over their ranges, its horizontal direction uniform in
    azimuth, and its vertical component ``f A`` with ``f`` uniform in
    ``[-vertical_fraction, vertical_fraction]`` (the horizontal part is ``A sqrt(1 - f^2)``, so
    the gust speed is ``A``).

    Parameters
    ----------
    amplitude, rise_time, start_time, hold_time : (float, float) or float
        ``(low, high)`` ranges, low <= high (a number means a fixed value). amplitude >= 0,
        rise_time > 0, start_time >= 0, hold_time >= 0 (``(inf, inf)``: hold for ever).
    vertical_fraction : float
        In [0, 1].
    probability : float
        Chance that an episode has a gust, in [0, 1].

    Notes
    -----
    :meth:`draw` takes ``N_UNIFORMS`` = 6 uniforms ``z``: ``z[0] < probability`` decides the
    gust, and ``z[0] / probability`` (uniform on [0, 1) given that it happens, and independent of
    the rest) gives the azimuth; ``z[1:5]`` amplitude, rise, start and hold time; ``z[5]`` the
    vertical fraction.
    """

    N_UNIFORMS = 6

    def __init__(self, amplitude=(0.5, 2.0), rise_time=(2.0, 10.0), start_time=(20.0, 80.0),
                 hold_time=(5.0, 30.0), vertical_fraction=0.2, probability=1.0) -> None:
        self.amplitude = _range(amplitude, "amplitude")
        self.rise_time = _range(rise_time, "rise_time", low_open=True)
        self.start_time = _range(start_time, "start_time")
        self.hold_time = _range(hold_time, "hold_time", allow_inf=True)
        self.vertical_fraction = _scalar(vertical_fraction, "vertical_fraction", low=0.0)
        if self.vertical_fraction > 1.0:
            raise ValueError(f"vertical_fraction must be in [0, 1], got {vertical_fraction!r}")
        self.probability = _scalar(probability, "probability", low=0.0)
        if self.probability > 1.0:
            raise ValueError(f"probability must be in [0, 1], got {probability!r}")

    @staticmethod
    def _pick(rng: tuple, z: float) -> float:
        lo, hi = rng
        return lo if lo == hi else lo + z * (hi - lo)

    def draw(self, z) -> Gust | None:
        """The gust of uniforms ``z`` (N_UNIFORMS,) in [0, 1), or None (no gust this episode)."""
        z = _vector(z, "z", self.N_UNIFORMS)
        if np.any(z < 0) or np.any(z >= 1):
            raise ValueError(f"z must lie in [0, 1), got {z.tolist()}")
        v = self._values(z)
        return None if v is None else Gust(v[0], v[1], v[2], start_time=v[3], hold_time=v[4])

    def _values(self, z) -> tuple | None:
        """``(amplitude, rise_time, direction, start_time, hold_time)`` of uniforms ``z``
        (unchecked), or None."""
        if not z[0] < self.probability:
            return None
        azimuth = 2.0 * math.pi * (z[0] / self.probability)
        f = self.vertical_fraction * (2.0 * z[5] - 1.0)
        h = math.sqrt(1.0 - f * f)
        direction = (h * math.cos(azimuth), h * math.sin(azimuth), f)
        return (float(self._pick(self.amplitude, z[1])), float(self._pick(self.rise_time, z[2])),
                direction, float(self._pick(self.start_time, z[3])),
                float(self._pick(self.hold_time, z[4])))

    def _draw_packed(self, z) -> np.ndarray | None:
        """``draw(z).pack()`` without building the :class:`Gust` (the reset path of the
        environments), to the bit; ``z`` (N_UNIFORMS,) in [0, 1) is not checked."""
        v = self._values(z)
        return None if v is None else _pack_gust(*v)

    def __repr__(self) -> str:
        return (f"GustDistribution(amplitude={self.amplitude}, rise_time={self.rise_time}, "
                f"start_time={self.start_time}, hold_time={self.hold_time}, "
                f"vertical_fraction={self.vertical_fraction}, probability={self.probability})")


# ---------------------------------------------------------------------------------------------
# The environment's keywords
# ---------------------------------------------------------------------------------------------

def _keyword_names(cls, drop=()) -> set:
    return {p for p in inspect.signature(cls.__init__).parameters if p not in ("self", *drop)}


def _rewrap(exc: Exception, keyword: str) -> Exception:
    return type(exc)(f"{keyword}: {exc}")


def turbulence_from_spec(spec, mean_wind_ned) -> DrydenTurbulence | None:
    """The turbulence an environment's ``turbulence`` keyword asks for.

    Parameters
    ----------
    spec : None, bool, float or dict
        None or False: no turbulence. A number k >= 0 (True means 1): the handbook intensities
        for this mean wind times k (k = 0: None). A dict of :class:`DrydenTurbulence` keyword
        arguments (all but ``mean_wind_ned``), optionally with ``"scale": k`` multiplying the
        intensities (handbook or given).
    mean_wind_ned : array_like (3,)
        The episode's mean wind, NED, m/s.
    """
    if spec is None or spec is False:
        return None
    if spec is True:
        spec = 1.0
    if isinstance(spec, numbers.Real):
        try:
            k = _scalar(spec, "turbulence", low=0.0)
        except ValueError as exc:
            raise ValueError(f"{exc} (the scale of the handbook intensities)") from None
        kwargs: dict = {}
    elif isinstance(spec, dict):
        allowed = _keyword_names(DrydenTurbulence, drop=("mean_wind_ned",)) | {"scale"}
        unknown = sorted(set(spec) - allowed, key=str)
        if unknown:
            raise ValueError(f"turbulence: unknown keys {unknown}; allowed: {sorted(allowed)}")
        kwargs = dict(spec)
        try:
            k = _scalar(kwargs.pop("scale", 1.0), "scale", low=0.0)
        except (TypeError, ValueError) as exc:
            raise _rewrap(exc, "turbulence") from None
    else:
        raise TypeError(f"turbulence must be None, a number >= 0 or a dict of DrydenTurbulence "
                        f"arguments, got {spec!r} ({type(spec).__name__})")
    if k == 0.0:
        return None
    try:
        turb = DrydenTurbulence(mean_wind_ned, **kwargs)
        if k != 1.0:
            kwargs["sigma"] = k * turb.sigma
            kwargs["seed"] = turb.seed
            kwargs["w20"] = turb.w20
            turb = DrydenTurbulence(mean_wind_ned, **kwargs)
    except (TypeError, ValueError) as exc:
        raise _rewrap(exc, "turbulence") from None
    return turb


def gusts_from_spec(spec) -> Gust | GustDistribution | None:
    """The gusts an environment's ``gusts`` keyword asks for.

    ``None`` or False: none; a :class:`Gust` or :class:`GustDistribution`: itself; True:
    ``GustDistribution()``; a dict of :class:`Gust` arguments: that fixed gust;
    ``{"random": {...}}``: ``GustDistribution(**{...})``.
    """
    if spec is None or spec is False:
        return None
    if spec is True:
        return GustDistribution()
    if isinstance(spec, (Gust, GustDistribution)):
        return spec
    if not isinstance(spec, dict):
        raise TypeError(f"gusts must be None, True, a Gust, a GustDistribution or a dict, "
                        f"got {spec!r} ({type(spec).__name__})")
    try:
        if "random" in spec:
            if len(spec) != 1:
                raise ValueError(f"a dict with 'random' must have no other keys, got "
                                 f"{sorted(spec, key=str)}")
            inner = spec["random"]
            if inner is None or inner is True:
                inner = {}
            if not isinstance(inner, dict):
                raise TypeError(f"'random' must map to a dict of GustDistribution arguments, "
                                f"got {inner!r}")
            allowed = _keyword_names(GustDistribution)
            unknown = sorted(set(inner) - allowed, key=str)
            if unknown:
                raise ValueError(f"unknown GustDistribution keys {unknown}; allowed: "
                                 f"{sorted(allowed)}")
            return GustDistribution(**inner)
        allowed = _keyword_names(Gust)
        unknown = sorted(set(spec) - allowed, key=str)
        if unknown:
            raise ValueError(f"unknown Gust keys {unknown}; allowed: {sorted(allowed)} "
                             f"(or {{'random': {{...}}}})")
        return Gust(**spec)
    except (TypeError, ValueError) as exc:
        raise _rewrap(exc, "gusts") from None
