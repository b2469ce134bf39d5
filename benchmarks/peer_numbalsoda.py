"""Optional peer of ``bench_single.py``: event-driven stick/slip with NumbaLSODA's DOP853.

NumbaLSODA (``pip install numbalsoda``; its build needs a Fortran compiler, e.g. Debian's
``gfortran``) integrates a compiled right-hand side (a numba ``cfunc``) to given output times, without
event location.  The driver below integrates the current mode (stick: the bit row and column of ``A``
zeroed; slip: ``A z + b_r r + b_d T_b(ω_b)``) over chunks of the output grid, finds the first grid
interval where the switching function changes sign (slip: ``d ω_b``; stick: ``T_s − |T1|``), locates the
event inside it by the Illinois method on re-integrations from the interval's start (to 1e-12 s), applies
the transition as :func:`bench_single.plain_scipy` does and carries on.  Only the model matrices and the
compiled friction law (:func:`stickslip.sim.laws_kernel._law`, the same formula as the bit–rock law's
``slip_torque``) come from stickslip.
"""

from __future__ import annotations

import time

import numpy as np

#: Output points integrated per call between events [-].
CHUNK = 200


def available() -> bool:
    """True when NumbaLSODA imports."""
    try:
        import numbalsoda  # noqa: F401
    except ImportError:
        return False
    return True


def _rhs(m: int, bit: int):
    """The compiled right-hand side for ``m`` states (data: W, d, law id, 6 law floats, stick flag, r,
    then A_slip, A_stick row-major, b_r, b_d)."""
    from numba import carray, cfunc
    from numbalsoda import lsoda_sig

    from stickslip.sim.laws_kernel import _law

    nd = 11 + 2 * m * m + 2 * m
    o_stick, o_br, o_bd = 11 + m * m, 11 + 2 * m * m, 11 + 2 * m * m + m

    @cfunc(lsoda_sig)
    def rhs(t, u, du, p):
        P = carray(p, (nd,))
        stick = P[9] > 0.5
        r = P[10]
        tb = 0.0
        if not stick:
            tb = _law(int(P[2]), P[3:9], P[0], P[1], u[bit])[0]
        o = o_stick if stick else 11
        for i in range(m):
            acc = P[o_br + i] * r + P[o_bd + i] * tb
            for j in range(m):
                acc += P[o + i * m + j] * u[j]
            du[i] = acc

    return rhs.address


class NumbaLsodaOpenLoop:
    """The open loop of a scenario (plant + constant-per-piece top torque) on NumbaLSODA's DOP853."""

    def __init__(self, plant, law, wob, torque, duration: float, dt_out: float):
        from stickslip.sim.laws_kernel import law_parameters

        m, self.bit = plant.m, plant.bit
        self.m = m
        A_stick = plant.A.copy()
        A_stick[self.bit, :] = 0.0
        A_stick[:, self.bit] = 0.0
        self.law = law
        self.law_id, self.par = law_parameters(law)
        self.wob, self.torque = wob, torque
        self.t1 = np.asarray(plant.T1_row, dtype=float)
        steps = int(round(duration / dt_out))
        self.grid = np.arange(steps + 1) * dt_out
        self.grid[-1] = duration
        self.data = np.concatenate([np.zeros(11), plant.A.ravel(), A_stick.ravel(), plant.B, plant.B1]).astype(float)
        self.data[2] = self.law_id
        self.data[3:9] = self.par
        self.address = _rhs(m, self.bit)
        #: Time spent inside the DOP853 calls of the last :meth:`run` [s] (the rest is the Python driver).
        self.in_calls_s = 0.0

    def _dop853(self, z0, times, rtol, atol):
        """One DOP853 call (timed into :attr:`in_calls_s`)."""
        from numbalsoda import dop853

        t0 = time.perf_counter()
        usol, ok = dop853(self.address, z0, times, data=self.data, rtol=rtol, atol=atol)
        self.in_calls_s += time.perf_counter() - t0
        return usol

    def _set(self, mode: int, t: float) -> float:
        """Mode and inputs of the piece at ``t``; returns the static limit T_s [N·m]."""
        W = self.wob(t)
        self.data[0] = W
        self.data[1] = float(mode) if mode else 1.0
        self.data[9] = 1.0 if mode == 0 else 0.0
        self.data[10] = self.torque(t)
        return self.law.static_torque(W)

    def _switch(self, mode: int, z: np.ndarray, Ts: float) -> float:
        """Switching function: crosses zero at the mode's event (stick: T_s − |T1|; slip: d ω_b)."""
        return Ts - abs(self.t1 @ z) if mode == 0 else mode * z[self.bit]

    def run(self, rtol: float, atol: float) -> np.ndarray:
        """States on the output grid (rows)."""
        grid, n = self.grid, self.grid.size
        self.in_calls_s = 0.0
        out = np.empty((n, self.m))
        z = np.zeros(self.m)
        out[0] = z
        t, i = 0.0, 0  # state z at time t; grid rows up to i written
        mode = 0
        Ts = self._set(mode, t)
        if abs(self.t1 @ z) > Ts:
            mode = 1 if self.t1 @ z > 0 else -1
            Ts = self._set(mode, t)
        while i < n - 1:
            j1 = min(i + CHUNK, n - 1)
            times = np.concatenate([[t], grid[i + 1 : j1 + 1]])
            usol = self._dop853(z, times, rtol, atol)
            if mode == 0:
                usol[:, self.bit] = 0.0
            sw = np.array([self._switch(mode, row, Ts) for row in usol[1:]])
            bad = np.flatnonzero(sw <= 0.0)
            if bad.size == 0:
                out[i + 1 : j1 + 1] = usol[1:]
                t, i, z = grid[j1], j1, usol[-1].copy()
                continue
            k = int(bad[0])  # the event lies in (times[k], times[k + 1]]
            out[i + 1 : i + 1 + k] = usol[1 : k + 1]
            t0, z0 = times[k], usol[k].copy()
            t, z = self._locate(mode, Ts, t0, z0, times[k + 1], sw[k] if k else self._switch(mode, z0, Ts),
                                sw[k], rtol, atol)
            i += k
            z = z.copy()
            if mode == 0:
                mode = 1 if self.t1 @ z > 0 else -1
            else:
                z[self.bit] = 0.0
                t1 = self.t1 @ z
                mode = 0 if abs(t1) <= Ts else (1 if t1 > 0 else -1)
            Ts = self._set(mode, t)
        return out

    def _locate(self, mode, Ts, t0, z0, t1, f0, f1, rtol, atol):
        """Event time and state in ``(t0, t1]`` by the Illinois method on re-integrations from ``(t0, z0)``."""
        a, b, fa, fb = t0, t1, f0, f1
        zb = None
        side = 0
        for _ in range(60):
            tm = b - fb * (b - a) / (fb - fa) if fb != fa else 0.5 * (a + b)
            if not a < tm < b:
                tm = 0.5 * (a + b)
            usol = self._dop853(z0, np.array([t0, tm]), rtol, atol)
            zm = usol[-1]
            if mode == 0:
                zm[self.bit] = 0.0
            fm = self._switch(mode, zm, Ts)
            if fm > 0.0:
                a, fa = tm, fm
                if side == -1:
                    fb *= 0.5
                side = -1
            else:
                b, fb, zb = tm, fm, zm.copy()
                if side == 1:
                    fa *= 0.5
                side = 1
            if b - a <= 1e-12 * max(1.0, b):
                break
        if zb is None:
            usol = self._dop853(z0, np.array([t0, b]), rtol, atol)
            zb = usol[-1].copy()
        return b, zb
