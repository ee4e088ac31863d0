"""The sparse QP of one real-time-iteration step, built once and updated in place.

Variables ``z = [x_0 .. x_N | v_0 .. v_{N-1} | s_1 .. s_N]``: the states and virtual inputs of
the prediction (:mod:`.prediction`) and one slack per stage for the soft attitude bound.
Rows: the initial state, the linearized stages ``x_{k+1} = A_k x_k + B_k v_k + c_k``, the
thrust set (a polygon inscribed in the disk ``|F| + |dT| <= 2 T_max``, and ``F_x >= 0`` with
``|dT| <= n_k . F`` for engines that do not reverse, ``n_k`` the thrust direction of the
linearization), the surface and tail boxes, the surface rate limits, and ``|phi|, |theta| <=
a_max + s_k``. The sparsity pattern never changes; :meth:`StageQP.update` writes the new
values into the constraint matrix through a fixed index map, so OSQP keeps its symbolic
factorization and warm start.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

__all__ = ["Weights", "StageQP"]

NX, NV = 12, 7


@dataclass(frozen=True)
class Weights:
    """Diagonal weights (Bryson: one over the acceptable deviation, squared) per second."""

    state: np.ndarray
    input: np.ndarray
    rate: np.ndarray
    slack_linear: float = 1e3
    slack_quadratic: float = 1e4
    #: Price input changes per second of the stage (``D / h``, the integral of the squared
    #: rate; the default) or per change (``D``; its closed loop chattered in 4-5 m/s of wind).
    rate_per_second: bool = True
    #: Proximal weights (one over the trusted deviation from the linearization, squared) on
    #: the states and inputs of every stage; ``None``: none.
    prox_state: np.ndarray | None = None
    prox_input: np.ndarray | None = None


class StageQP:
    """The QP of a prediction with stage lengths ``H`` for one airship.

    Parameters
    ----------
    H : ndarray (N,)
        Stage lengths, s.
    limits : ndarray (6,)
        ``[t_min, t_max, mu_min, mu_max, d_max, tail_max]`` of one engine.
    fin_rate : float
        Surface rate limit, rad/s.
    max_angle : float
        Soft bound on roll and pitch, rad.
    settings : dict
        Settings of the solver.
    backend : {"piqp", "osqp"}
        PIQP (interior point, the default: a fixed small number of iterations whatever the
        conditioning) or OSQP (ADMM, warm-started).
    """

    def __init__(self, H, limits, fin_rate: float, max_angle: float, settings: dict,
                 backend: str = "piqp") -> None:
        if backend not in ("piqp", "osqp"):
            raise ValueError(f"backend must be 'piqp' or 'osqp', got {backend!r}")
        self.backend = backend
        self.H = np.asarray(H, dtype=float)
        N = self.N = len(self.H)
        self.limits = np.asarray(limits, dtype=float)
        tmin, tmax = self.limits[0], self.limits[1]
        self.reversible = tmin < 0.0
        self.nX, self.nV, self.nS = (N + 1) * NX, N * NV, N
        self.nz = self.nX + self.nV + self.nS
        step = math.radians(30.0)
        if self.reversible:
            angles = np.arange(12) * step
        else:
            angles = np.linspace(-math.pi / 2, math.pi / 2, 7)
        self.dirs = np.stack([np.cos(angles), np.sin(angles)], 1)
        r_max = 2.0 * max(tmax, -tmin) * math.cos(step / 2)
        rows, cols, vals, lo, hi = [], [], [], [], []
        self._var = {}  # name -> slice into the COO value list of values that change
        r = 0

        def add(rr, cc, vv):
            rows.extend(rr)
            cols.extend(cc)
            vals.extend(vv)

        def xi(k, i):
            return k * NX + i

        def vi(k, i):
            return self.nX + k * NV + i

        def si(k):  # slack of stage k = 1..N
            return self.nX + self.nV + (k - 1)

        # initial state
        add(range(NX), [xi(0, i) for i in range(NX)], [1.0] * NX)
        lo += [0.0] * NX
        hi += [0.0] * NX
        r = NX
        self.row_x0 = slice(0, NX)
        # dynamics: x_{k+1} - A_k x_k - B_k v_k = c_k
        a0 = len(vals)
        for k in range(N):
            for i in range(NX):
                for j in range(NX):
                    rows.append(r + i)
                    cols.append(xi(k, j))
                    vals.append(1.0)
                for j in range(NV):
                    rows.append(r + i)
                    cols.append(vi(k, j))
                    vals.append(1.0)
                rows.append(r + i)
                cols.append(xi(k + 1, i))
                vals.append(1.0)
            r += NX
        self._dyn_vals = slice(a0, len(vals))
        self.row_dyn = slice(NX, r)
        lo += [0.0] * (N * NX)
        hi += [0.0] * (N * NX)
        # thrust polygon: d . F +/- dT <= r_max
        for k in range(N):
            for d in self.dirs:
                for sgn in (1.0, -1.0):
                    add([r] * 3, [vi(k, 0), vi(k, 1), vi(k, 2)], [d[0], d[1], sgn])
                    lo.append(-np.inf)
                    hi.append(r_max)
                    r += 1
        # engines that do not reverse: F_x >= 0 and |dT| <= n_k . F
        a1 = len(vals)
        self.row_dt = r
        if not self.reversible:
            for k in range(N):
                add([r], [vi(k, 0)], [1.0])
                lo.append(0.0)
                hi.append(np.inf)
                r += 1
                for sgn in (1.0, -1.0):
                    add([r] * 3, [vi(k, 0), vi(k, 1), vi(k, 2)], [1.0, 0.0, sgn])
                    lo.append(0.0)
                    hi.append(np.inf)
                    r += 1
        self._dt_vals = slice(a1, len(vals))
        # boxes: surfaces and tail
        dmax, tail = self.limits[4], self.limits[5]
        box_lo = np.array([-dmax, -dmax, -dmax, -tail])
        for k in range(N):
            add(range(r, r + 4), [vi(k, 3 + i) for i in range(4)], [1.0] * 4)
            lo += list(box_lo)
            hi += list(-box_lo)
            r += 4
        # surface rates (k = 0 against the last command: bounds shifted in update)
        self.row_rate0 = r
        for k in range(N):
            for i in range(3):
                if k == 0:
                    add([r], [vi(0, 3 + i)], [1.0])
                else:
                    add([r, r], [vi(k, 3 + i), vi(k - 1, 3 + i)], [1.0, -1.0])
                lim = fin_rate * self.H[k]
                lo.append(-lim)
                hi.append(lim)
                r += 1
        self.rate_lim0 = fin_rate * self.H[0]
        # soft attitude: |phi_k|, |theta_k| <= a + s_k, s_k >= 0
        for k in range(1, N + 1):
            for i in (3, 4):
                add([r, r], [xi(k, i), si(k)], [1.0, -1.0])
                lo.append(-np.inf)
                hi.append(max_angle)
                r += 1
                add([r, r], [xi(k, i), si(k)], [1.0, 1.0])
                lo.append(-max_angle)
                hi.append(np.inf)
                r += 1
            add([r], [si(k)], [1.0])
            lo.append(0.0)
            hi.append(np.inf)
            r += 1
        self.m = r
        self._vals = np.asarray(vals, dtype=float)
        ids = np.arange(1, len(vals) + 1, dtype=float)
        Acsc = sp.csc_matrix((ids, (rows, cols)), shape=(self.m, self.nz))
        self._perm = Acsc.data.astype(np.int64) - 1
        self.A = sp.csc_matrix((self._vals[self._perm], Acsc.indices, Acsc.indptr),
                               shape=(self.m, self.nz))
        self.l = np.asarray(lo, dtype=float)
        self.u = np.asarray(hi, dtype=float)
        self._eq = np.zeros(self.m, dtype=bool)
        self._eq[:NX * (N + 1)] = True
        # the equality and inequality blocks, each with its own map from the value list
        self._blocks = []
        for mask in (self._eq, ~self._eq):
            sub = Acsc[mask]
            sub.sort_indices()
            self._blocks.append((sub.data.astype(np.int64) - 1, sub.indices, sub.indptr,
                                 sub.shape))
        self.settings = settings
        self.solver = None
        self._ready = False
        self._P = None

    def set_cost(self, x_ref, v_ref, weights: Weights, P_term) -> None:
        """Quadratic cost about the references ``x_ref`` (12,), ``v_ref`` (7,) with the
        terminal weight ``P_term`` (12 x 12); the rate cost of stage 0 is taken against the
        previous command given to :meth:`update`."""
        N, H = self.N, self.H
        Qd = np.asarray(weights.state) ** -2.0
        Rd = np.asarray(weights.input) ** -2.0
        Dd = np.asarray(weights.rate) ** -2.0
        diag = np.zeros(self.nz)
        q = np.zeros(self.nz)
        for k in range(1, N):
            diag[k * NX:(k + 1) * NX] = Qd * H[k - 1]
        # inputs: R h_k on v_k; each change v_k - v_{k-1} costs D / h_k (rate_per_second, the
        # integral of the squared rate) or D (per change: a change is then no cheaper on the
        # long late stages than now)
        Dk = [Dd / H[k] if weights.rate_per_second else Dd for k in range(N)]
        for k in range(N):
            s = self.nX + k * NV
            diag[s:s + NV] += Rd * H[k] + Dk[k]
            if k + 1 < N:
                diag[s:s + NV] += Dk[k + 1]
        off = np.zeros(self.nz)  # coupling v_k, v_{k+1}: -D
        for k in range(N - 1):
            s = self.nX + k * NV
            off[s:s + NV] = -Dk[k + 1]
        diag[self.nX + self.nV:] = weights.slack_quadratic
        # proximal term about the linearization (a trust region in cost form; at a fixed
        # point of the iteration it vanishes, so it changes the path, not the solution)
        prox = np.zeros(self.nz)
        if weights.prox_state is not None:
            for k in range(1, N + 1):
                prox[k * NX:(k + 1) * NX] = np.asarray(weights.prox_state) ** -2.0
        if weights.prox_input is not None:
            for k in range(N):
                prox[self.nX + k * NV:self.nX + (k + 1) * NV] = (
                    np.asarray(weights.prox_input) ** -2.0)
        self._prox = prox
        diag += prox
        Pm = sp.diags(diag, format="csc")
        Pm = Pm + sp.diags(off[:-NV], NV, shape=(self.nz, self.nz), format="csc")
        T = sp.lil_matrix((self.nz, self.nz))
        T[N * NX:(N + 1) * NX, N * NX:(N + 1) * NX] = P_term
        Pm = (Pm + T.tocsc())
        self._P = sp.triu(2.0 * Pm, format="csc")
        self._Qd, self._Pt = Qd, np.asarray(P_term, dtype=float)
        self._Rd = Rd
        q[self.nX + self.nV:] = weights.slack_linear
        self._q_base = q
        self.set_state_reference(x_ref)
        self.set_input_reference(v_ref)
        self._v_rate = Dk[0]
        self._ready = False

    def set_state_reference(self, x_ref) -> None:
        """Move the states' reference (the cost's linear term) to ``x_ref`` (12,); the
        quadratic term, and so the solver's factorization, stays."""
        x_ref = np.asarray(x_ref, dtype=float)
        for k in range(1, self.N):
            self._q_base[k * NX:(k + 1) * NX] = -2.0 * self._Qd * self.H[k - 1] * x_ref
        self._q_base[self.N * NX:(self.N + 1) * NX] = -2.0 * (self._Pt @ x_ref)

    def set_input_reference(self, v_ref) -> None:
        """Move the inputs' reference (the cost's linear term) to ``v_ref`` (7,)."""
        for k in range(self.N):
            s = self.nX + k * NV
            self._q_base[s:s + NV] = -2.0 * self._Rd * self.H[k] * np.asarray(v_ref)

    def update(self, x0, A, B, c, Vb, v_prev, Xb=None) -> None:
        """New linearization: initial state, stage matrices, the thrust directions of ``Vb``,
        and the previous command ``v_prev`` (rate cost and surface rate bound of stage 0);
        ``Xb`` (N + 1, 12), the linearization's states, centres the proximal term."""
        N = self.N
        dyn = np.empty((N, NX, NX + NV + 1))
        dyn[:, :, :NX] = -A
        dyn[:, :, NX:NX + NV] = -B
        dyn[:, :, -1] = 1.0
        self._vals[self._dyn_vals] = dyn.ravel()
        if not self.reversible:
            F = Vb[:, :2]
            nrm = np.hypot(F[:, 0], F[:, 1])
            n = np.where(nrm[:, None] > 1e-3, F / np.maximum(nrm, 1e-12)[:, None],
                         np.array([1.0, 0.0]))
            vals = np.empty((N, 7))
            vals[:, 0] = 1.0
            vals[:, 1], vals[:, 2], vals[:, 3] = n[:, 0], n[:, 1], 1.0
            vals[:, 4], vals[:, 5], vals[:, 6] = n[:, 0], n[:, 1], -1.0
            self._vals[self._dt_vals] = vals.ravel()
        self.l[self.row_x0] = x0
        self.u[self.row_x0] = x0
        self.l[self.row_dyn] = c.ravel()
        self.u[self.row_dyn] = c.ravel()
        r0 = self.row_rate0
        self.l[r0:r0 + 3] = v_prev[3:6] - self.rate_lim0
        self.u[r0:r0 + 3] = v_prev[3:6] + self.rate_lim0
        q = self._q_base.copy()
        q[self.nX:self.nX + NV] -= 2.0 * self._v_rate * np.asarray(v_prev)
        if Xb is not None and np.any(self._prox):
            q -= 2.0 * self._prox * self.stack(Xb, Vb)
        self.q = q
        if self.backend == "osqp":
            Ax = self._vals[self._perm]
            Am = sp.csc_matrix((Ax, self.A.indices, self.A.indptr), shape=self.A.shape)
            if not self._ready:
                import osqp

                self.solver = osqp.OSQP()
                self.solver.setup(P=self._P, q=q, A=Am, l=self.l, u=self.u, **self.settings)
                self._ready = True
            else:
                self.solver.update(q=q, l=self.l, u=self.u, Ax=Ax)
            return
        eq = self._eq
        Aeq, G = (sp.csc_matrix((self._vals[p], ind, ptr), shape=shape)
                  for p, ind, ptr, shape in self._blocks)
        if not self._ready:
            import piqp

            self.solver = piqp.SparseSolver()
            for k, v in self.settings.items():
                if k == "kkt_solver":
                    v = getattr(piqp.KKTSolver, v)
                setattr(self.solver.settings, k, v)
            self.solver.setup(self._P, q, Aeq, self.l[eq], G, self.l[~eq], self.u[~eq])
            self._ready = True
        else:
            self.solver.update(c=q, A=Aeq, b=self.l[eq], G=G, h_l=self.l[~eq],
                               h_u=self.u[~eq])

    def solve(self, z0=None):
        """Solve (OSQP warm-started from ``z0`` if given); returns ``(z, ok, iterations)``."""
        if self.backend == "osqp":
            if z0 is not None:
                self.solver.warm_start(x=z0)
            res = self.solver.solve()
            ok = res.info.status_val in (1, 2) and res.x is not None and np.all(
                np.isfinite(res.x))
            return res.x, ok, res.info.iter
        status = self.solver.solve()
        res = self.solver.result
        x = np.asarray(res.x)
        ok = status.value == 1 and np.all(np.isfinite(x))
        return x, ok, res.info.iter

    def split(self, z):
        """States (N + 1, 12), virtual inputs (N, 7) and slacks (N,) of a solution."""
        X = z[:self.nX].reshape(self.N + 1, NX)
        V = z[self.nX:self.nX + self.nV].reshape(self.N, NV)
        return X, V, z[self.nX + self.nV:]

    def stack(self, X, V, S=None):
        """The variable vector of states, inputs and slacks."""
        S = np.zeros(self.N) if S is None else S
        return np.concatenate([np.ravel(X), np.ravel(V), S])
