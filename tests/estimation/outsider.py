"""Independent surface-log generator for acceptance tests of the bit-speed estimator.

This module does **not** use the project's simulation engines.  It writes the
paper's 4-DOF torsional drillstring (rotary table, pipe, collar, bit) out by
hand from eqs. (1)–(4) of the paper, in absolute angles,

    J θ'' + (C1 + C2) θ' + K θ = S_r T_r + S_b T_b,      S_r = e_r,  S_b = −e_b,

with Table 1's values, and integrates it with :func:`scipy.integrate.solve_ivp`
phase by phase, using event functions for the stick/slip switches of the
Karnopp law in its limit φ → 0:

* **slip** (direction ``s = ±1``): ``T_b = s W R_b μ(ω_b)``,
  ``μ(ω) = μ_c + (μ_s − μ_c) exp(−γ_b |ω| / v_f)``; the phase ends when
  ``ω_b`` reaches 0.  If the reaction torque
  ``T1 = c_b (ω_c − ω_b) + k_b (θ_c − θ_b) − d_b ω_b`` is then at most the
  static torque ``T_s = μ_s W R_b`` the bit sticks, otherwise it slips on in
  the direction of ``T1``;
* **stick** (``ω_b ≡ 0``, ``T_b = T1``): the phase ends when ``|T1|`` exceeds
  ``T_s`` (breakaway in the direction of ``T1``).

Top torque and weight on bit are piecewise linear in time (steps and ramps);
the integration is split at every knot, and a WOB step during a stick phase
re-checks the breakaway condition.

:func:`random_case` draws the conditions an outside tester might pick (torque
level, steps and ramps, WOB steps, friction mismatch, start at rest or
rotating, start time, sample clock, noise levels and seeds per channel, a
torque-sensor offset), :func:`simulate` makes the truth, :func:`record` samples
it like a rig logger and :func:`write_csv` writes the CSV
(``t_s, omega_top_rad_s, torque_top_Nm, wob_N``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

#: Table 1 of the paper, SI units.
TABLE1 = {
    "J_r": 930.0, "J_p": 2782.25, "J_c": 750.0, "J_b": 471.97,  # [kg·m²]
    "k_p": 698.06, "k_c": 1080.0, "k_b": 907.48,  # [N·m/rad]
    "c_p": 139.61, "c_c": 190.0, "c_b": 181.49,  # [N·m·s/rad]
    "d_r": 425.0, "d_p": 0.0, "d_c": 0.0, "d_b": 50.0,  # [N·m·s/rad]
    "R_b": 0.1556,  # [m]
    "mu_s": 0.8, "mu_c": 0.5, "gamma_b": 0.9, "v_f": 1.0,  # [-], [-], [-], [rad/s]
    "wob": 97347.0,  # [N]
}


def chain_matrices(p: dict = TABLE1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Inertia, total damping and stiffness matrices of eq. (1).

    Parameters
    ----------
    p : dict
        Table 1 parameters (SI).

    Returns
    -------
    J : ndarray, shape (4, 4)
        ``diag(J_r, J_p, J_c, J_b)`` [kg·m²].
    C : ndarray, shape (4, 4)
        ``C1 + C2``: local plus mutual damping [N·m·s/rad].
    K : ndarray, shape (4, 4)
        Stiffness [N·m/rad].
    """
    J = np.diag([p["J_r"], p["J_p"], p["J_c"], p["J_b"]])
    c1 = np.diag([p["d_r"], p["d_p"], p["d_c"], p["d_b"]])
    cp, cc, cb = p["c_p"], p["c_c"], p["c_b"]
    kp, kc, kb = p["k_p"], p["k_c"], p["k_b"]
    c2 = np.array([
        [cp, -cp, 0.0, 0.0],
        [-cp, cp + cc, -cc, 0.0],
        [0.0, -cc, cc + cb, -cb],
        [0.0, 0.0, -cb, cb],
    ])
    K = np.array([
        [kp, -kp, 0.0, 0.0],
        [-kp, kp + kc, -kc, 0.0],
        [0.0, -kc, kc + kb, -kb],
        [0.0, 0.0, -kb, kb],
    ])
    return J, c1 + c2, K


def twist_state_matrix(p: dict = TABLE1) -> np.ndarray:
    """The hand-written model in the paper's state order (5), for cross-checks.

    State ``x = [ω_r, ω_p, ω_c, ω_b, θ_r − θ_p, θ_p − θ_c, θ_c − θ_b]`` (ERRATA 1).

    Returns
    -------
    ndarray, shape (7, 7)
        ``A`` with ``ẋ = A x + B T_r + B1 T_b``.
    """
    J, C, K = chain_matrices(p)
    Ji = np.linalg.inv(J)
    # θ = T z + θ_b 1 with z the twists; K 1 = 0, so K θ = K T z
    D = np.array([[1.0, -1.0, 0.0, 0.0], [0.0, 1.0, -1.0, 0.0], [0.0, 0.0, 1.0, -1.0]])  # z = D θ
    T = np.array([[1.0, 1.0, 1.0], [0.0, 1.0, 1.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])  # θ − θ_b = T z
    A = np.zeros((7, 7))
    A[:4, :4] = -Ji @ C
    A[:4, 4:] = -Ji @ K @ T
    A[4:, :4] = D
    return A


def first_natural_frequency(p: dict = TABLE1) -> float:
    """First elastic undamped natural frequency ``sqrt(eig(K, J))`` [rad/s]."""
    J, _, K = chain_matrices(p)
    lam = np.sort(np.linalg.eigvals(np.linalg.solve(J, K)).real)
    return float(math.sqrt(lam[1]))  # lam[0] is the rigid-body mode


class Piecewise:
    """Piecewise-linear signal of time: ``value(t)`` between knots, constant outside.

    A time given twice is a step; the second value holds from that time on.

    Parameters
    ----------
    times : sequence of float
        Knot times [s], non-decreasing.
    values : sequence of float
        Values at the knots (unit of the signal).
    """

    def __init__(self, times, values) -> None:
        self.times = np.asarray(times, dtype=float)
        self.values = np.asarray(values, dtype=float)

    def __call__(self, t: float) -> float:
        tt, vv = self.times, self.values
        if t < tt[0]:
            return float(vv[0])
        i = int(np.searchsorted(tt, t, side="right")) - 1
        if i >= tt.size - 1:
            return float(vv[-1])
        t0, t1 = tt[i], tt[i + 1]
        return float(vv[i] + (vv[i + 1] - vv[i]) * (t - t0) / (t1 - t0))

    def at(self, t) -> np.ndarray:
        """Vectorised evaluation."""
        return np.array([self(x) for x in np.asarray(t, dtype=float).ravel()])

    def knots(self) -> list[float]:
        """Distinct knot times [s]."""
        return sorted({float(x) for x in self.times})

    @classmethod
    def constant(cls, value: float) -> "Piecewise":
        """A constant signal."""
        return cls([0.0], [value])


@dataclass
class Truth:
    """Simulated truth, as a list of phases with dense output.

    Attributes
    ----------
    segments : list of tuple
        ``(t0, t1, mode, sol, theta_b)``: ``mode`` 0 = stick, ±1 = slip
        direction; ``sol`` the dense output (8 states in slip; 6 states
        ``[θ_r, θ_p, θ_c, ω_r, ω_p, ω_c]`` in stick, with the bit held at
        ``theta_b``).
    duration : float
        Simulated time [s].
    """

    segments: list = field(default_factory=list)
    duration: float = 0.0

    def _locate(self, t: np.ndarray) -> np.ndarray:
        starts = np.array([s[0] for s in self.segments])
        return np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(self.segments) - 1)

    def states(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Top speed, bit speed [rad/s] and stick flag at times ``t`` [s]."""
        t = np.asarray(t, dtype=float)
        idx = self._locate(t)
        w_top = np.empty(t.size)
        w_bit = np.empty(t.size)
        stuck = np.zeros(t.size, dtype=bool)
        for i in np.unique(idx):
            sel = idx == i
            t0, t1, mode, sol, _ = self.segments[i]
            tt = np.clip(t[sel], t0, t1)
            x = sol(tt)
            if mode == 0:
                w_top[sel] = x[3]
                w_bit[sel] = 0.0
                stuck[sel] = True
            else:
                w_top[sel] = x[4]
                w_bit[sel] = x[7]
        return w_top, w_bit, stuck

    def n_breakaways(self, t_from: float = 0.0) -> int:
        """Stick-to-slip transitions after ``t_from`` [s]."""
        segs = self.segments
        return sum(1 for a, b in zip(segs[:-1], segs[1:]) if a[2] == 0 and b[2] != 0 and b[0] >= t_from)


def simulate(
    top_torque: Piecewise,
    wob: Piecewise,
    duration: float,
    friction: dict | None = None,
    omega0: float = 0.0,
    p: dict = TABLE1,
    rtol: float = 1e-8,
) -> Truth:
    """Event-driven simulation of the 4-DOF string under the Karnopp law.

    Parameters
    ----------
    top_torque : Piecewise
        Top-drive torque ``T_r(t)`` [N·m].
    wob : Piecewise
        Weight on bit ``W(t)`` [N].
    duration : float
        End time [s].
    friction : dict, optional
        ``mu_s, mu_c, gamma_b, v_f`` of the true rock (default Table 1).
    omega0 : float
        Initial speed of every element [rad/s]; 0 = at rest with relaxed
        springs (bit stuck), otherwise steady rotation with the twists in
        equilibrium with ``T_r(0)``.
    p : dict
        String parameters (Table 1).
    rtol : float
        Relative tolerance of the integrator [-].

    Returns
    -------
    Truth
    """
    fr = {k: p[k] for k in ("mu_s", "mu_c", "gamma_b", "v_f")}
    fr.update(friction or {})
    J, C, K = chain_matrices(p)
    Jd = np.diag(J)
    R_b, d_b, c_b, k_b = p["R_b"], p["d_b"], p["c_b"], p["k_b"]

    def t_static(t):
        return fr["mu_s"] * wob(t) * R_b

    def friction_torque(t, w_b, s):
        mu = fr["mu_c"] + (fr["mu_s"] - fr["mu_c"]) * math.exp(-fr["gamma_b"] * abs(w_b) / fr["v_f"])
        return s * mu * wob(t) * R_b

    def reaction(theta, omega):
        return c_b * (omega[2] - omega[3]) + k_b * (theta[2] - theta[3]) - d_b * omega[3]

    def rhs_slip(s):
        def f(t, x):
            th, om = x[:4], x[4:]
            force = -C @ om - K @ th
            force[0] += top_torque(t)
            force[3] -= friction_torque(t, om[3], s)
            return np.concatenate([om, force / Jd])
        return f

    def rhs_stick(theta_b):
        def f(t, x):
            th = np.array([x[0], x[1], x[2], theta_b])
            om = np.array([x[3], x[4], x[5], 0.0])
            force = -C @ om - K @ th
            force[0] += top_torque(t)
            return np.concatenate([om[:3], force[:3] / Jd[:3]])
        return f

    # initial state
    theta = np.zeros(4)
    omega = np.full(4, float(omega0))
    if omega0 != 0.0:
        # steady rotation: link j carries T_r − Σ_{i<=j} d_i ω0; θ_b = 0
        d = np.array([p["d_r"], p["d_p"], p["d_c"]])
        carried = top_torque(0.0) - np.cumsum(d) * omega0
        twists = carried / np.array([p["k_p"], p["k_c"], p["k_b"]])
        theta = np.array([twists.sum(), twists[1:].sum(), twists[2], 0.0])
        mode = 1 if omega0 > 0 else -1
    else:
        mode = 0
    knots = sorted(set(top_torque.knots()) | set(wob.knots()) | {duration})
    knots = [k for k in knots if 0.0 < k <= duration]
    truth = Truth(duration=duration)
    t = 0.0
    guard = 0
    while t < duration - 1e-12:
        guard += 1
        if guard > 100_000:
            raise RuntimeError("too many phases")
        t_end = min(k for k in knots if k > t + 1e-12)
        if mode == 0:
            theta_b = theta[3]
            x0 = np.concatenate([theta[:3], omega[:3]])

            def brk_pos(tt, x, theta_b=theta_b):
                return c_b * x[5] + k_b * (x[2] - theta_b) - t_static(tt)

            def brk_neg(tt, x, theta_b=theta_b):
                return -(c_b * x[5] + k_b * (x[2] - theta_b)) - t_static(tt)

            for ev in (brk_pos, brk_neg):
                ev.terminal, ev.direction = True, 1.0
            sol = solve_ivp(rhs_stick(theta_b), (t, t_end), x0, method="DOP853", rtol=rtol, atol=1e-9,
                            dense_output=True, events=(brk_pos, brk_neg))
            t1 = float(sol.t[-1])
            truth.segments.append((t, t1, 0, sol.sol, theta_b))
            xe = sol.y[:, -1]
            theta = np.array([xe[0], xe[1], xe[2], theta_b])
            omega = np.array([xe[3], xe[4], xe[5], 0.0])
            if sol.status == 1:
                mode = 1 if sol.t_events[0].size else -1
            else:
                # knot: a WOB drop may release the bit
                t1r = reaction(theta, omega)
                if abs(t1r) > t_static(t1 + 1e-9):
                    mode = 1 if t1r > 0 else -1
        else:
            s = mode

            def stop(tt, x, s=s):
                return s * x[7]

            stop.terminal, stop.direction = True, -1.0
            x0 = np.concatenate([theta, omega])
            sol = solve_ivp(rhs_slip(s), (t, t_end), x0, method="DOP853", rtol=rtol, atol=1e-9,
                            dense_output=True, events=(stop,))
            t1 = float(sol.t[-1])
            truth.segments.append((t, t1, s, sol.sol, None))
            xe = sol.y[:, -1]
            theta, omega = xe[:4].copy(), xe[4:].copy()
            if sol.status == 1:
                omega[3] = 0.0
                t1r = reaction(theta, omega)
                if abs(t1r) <= t_static(t1):
                    mode = 0
                else:
                    mode = 1 if t1r > 0 else -1
                    if mode == s:  # grazing zero: nudge on
                        omega[3] = s * 1e-9
        t = t1
    return truth


@dataclass
class Case:
    """Conditions of one outsider log (everything needed to make it again).

    Attributes
    ----------
    name : str
    top_torque : Piecewise
        True top-drive torque [N·m] on simulation time.
    wob : Piecewise
        True weight on bit [N] on simulation time.
    friction : dict
        True ``mu_s, mu_c, gamma_b`` (``v_f`` = Table 1).
    factors : dict
        Truth / model factors of the friction parameters [-].
    duration : float
        Logged length [s].
    warmup : float
        Unlogged simulated time before the log starts [s] (0 = the log
        starts with the simulation).
    omega0 : float
        Initial speed of the simulation [rad/s] (0 = at rest, bit stuck).
    t_start : float
        Clock time of the first logged sample [s].
    rate_hz : float
        Actual rate of the logger clock [Hz].
    jitter_s : float
        Standard deviation of the time-stamp jitter [s].
    stamp_decimals : int
        Decimals the time stamps are written with.
    noise : dict
        Standard deviations: ``speed`` [rad/s], ``torque`` [N·m], ``wob`` [N].
    torque_offset : float
        Constant bias of the torque sensor [N·m].
    seed : int
        Seed of everything random in the log.
    """

    name: str
    top_torque: Piecewise
    wob: Piecewise
    friction: dict
    factors: dict
    duration: float
    warmup: float = 0.0
    omega0: float = 0.0
    t_start: float = 0.0
    rate_hz: float = 100.0
    jitter_s: float = 0.0
    stamp_decimals: int = 4
    noise: dict = field(default_factory=lambda: {"speed": 0.05, "torque": 50.0, "wob": 500.0})
    torque_offset: float = 0.0
    seed: int = 0

    def describe(self) -> str:
        """One line of the conditions."""
        f = ", ".join(f"{k} {100 * (v - 1):+.0f}%" for k, v in self.factors.items() if abs(v - 1) > 1e-9)
        tq = "/".join(f"{v / 1e3:.2f}" for v in self.top_torque.values)
        wb = "/".join(f"{v / 1e3:.0f}" for v in self.wob.values)
        start = "rest" if self.omega0 == 0 and self.warmup == 0 else (
            f"warm {self.warmup:.0f}s" if self.warmup else f"w0 {self.omega0:.1f}")
        return (f"{self.name}: T {tq} kNm, W {wb} kN, {f or 'no mismatch'}; {self.duration:.0f} s, start {start}, "
                f"t0 {self.t_start:g}, {self.rate_hz:g} Hz, offset {self.torque_offset:+.0f} Nm")


def regime(torque: float, wob: float, friction: dict, duration: float = 120.0) -> str:
    """Open-loop regime from rest under constant torque and WOB.

    Parameters
    ----------
    torque : float
        Top torque [N·m].
    wob : float
        Weight on bit [N].
    friction : dict
        True ``mu_s, mu_c, gamma_b``.
    duration : float
        Simulated time [s]; the second half is judged.

    Returns
    -------
    str
        ``"stuck"`` (the bit ends stuck for good), ``"stick-slip"`` (at
        least 3 breakaways in the second half) or ``"slip"`` (steady rotation).
    """
    tr = simulate(Piecewise.constant(torque), Piecewise.constant(wob), duration, friction, rtol=1e-6)
    if tr.n_breakaways(0.5 * duration) >= 3:
        return "stick-slip"
    return "stuck" if tr.segments[-1][2] == 0 else "slip"


def stick_slip_band(wob: float, friction: dict, tol: float = 15.0) -> tuple[float, float]:
    """Range of constant top torques that give sustained stick–slip from rest.

    Below the band the bit stays stuck after its first stop, above it the
    string settles into steady rotation.  The band is found by bisection
    between the Coulomb torque and 1.2 times the static torque.

    Parameters
    ----------
    wob : float
        Weight on bit [N].
    friction : dict
        True ``mu_s, mu_c, gamma_b``.
    tol : float
        Accuracy of the band edges [N·m].

    Returns
    -------
    (float, float)
        Lower and upper edge [N·m] (both inside the band).
    """
    lo = friction["mu_c"] * wob * TABLE1["R_b"]
    hi = 1.2 * friction["mu_s"] * wob * TABLE1["R_b"]
    inside = None
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        r = regime(mid, wob, friction)
        if r == "stick-slip":
            inside = mid
            break
        if r == "stuck":
            lo = mid
        else:
            hi = mid
        if hi - lo < tol:
            break
    if inside is None:
        raise ValueError(f"no sustained stick-slip for WOB {wob:g} N and friction {friction}")
    a, b = lo, inside  # stuck / stick-slip
    while b - a > tol:
        mid = 0.5 * (a + b)
        a, b = (a, mid) if regime(mid, wob, friction) == "stick-slip" else (mid, b)
    c, d = inside, hi  # stick-slip / slip
    while d - c > tol:
        mid = 0.5 * (c + d)
        c, d = (mid, d) if regime(mid, wob, friction) == "stick-slip" else (c, mid)
    return b, c


def random_case(seed: int, name: str | None = None) -> Case:
    """Draw the conditions of one log as an outside tester might.

    Parameters
    ----------
    seed : int
        Seed of the draw (also of the log's noise).
    name : str, optional
        Label (default ``outsider-<seed>``).

    Returns
    -------
    Case
        WOB 80–120 kN, sometimes with a step; each of ``mu_s, mu_c,
        gamma_b`` off by ±5–30 % (one, two or all three); top torque
        constant, with steps or with ramps, every level inside the band of
        sustained stick–slip of the true rock at the WOB of the moment
        (:func:`stick_slip_band`); 100–200 s; start at rest, after an
        unlogged warm-up, or from steady rotation; start time, logger
        clock, time-stamp jitter and decimals, noise levels (one stream per
        channel) and a torque-sensor offset drawn too.
    """
    rng = np.random.default_rng(seed)
    duration = float(rng.choice([100.0, 120.0, 150.0, 200.0]))
    # friction mismatch
    keys = ["mu_s", "mu_c", "gamma_b"]
    n_off = int(rng.choice([1, 2, 3], p=[0.3, 0.3, 0.4]))
    off = list(rng.choice(keys, size=n_off, replace=False))
    factors = {k: 1.0 for k in keys}
    for k in off:
        factors[k] = 1.0 + float(rng.choice([-1.0, 1.0])) * float(rng.uniform(0.05, 0.30))
    friction = {k: TABLE1[k] * factors[k] for k in keys}
    # WOB: constant or one step
    w0 = float(rng.uniform(80e3, 120e3))
    t_wstep = None
    if rng.random() < 0.4:
        t_wstep = float(rng.uniform(0.3, 0.7) * duration)
        w1 = float(np.clip(w0 + rng.choice([-1, 1]) * rng.uniform(5e3, 20e3), 80e3, 120e3))
        wob = Piecewise([0.0, t_wstep, t_wstep], [w0, w0, w1])
    else:
        w1 = w0
        wob = Piecewise.constant(w0)
    band0 = stick_slip_band(w0, friction)
    band1 = band0 if t_wstep is None else stick_slip_band(w1, friction)

    def level(band, lo=0.1, hi=0.9):
        return float(band[0] + rng.uniform(lo, hi) * (band[1] - band[0]))

    kind = str(rng.choice(["constant", "steps", "ramps"], p=[0.4, 0.3, 0.3]))
    tt, vals = [0.0], [level(band0)]
    if kind != "constant":
        n = int(rng.integers(1, 4))
        for ti in np.sort(rng.uniform(0.15, 0.85, n) * duration):
            if ti <= tt[-1] + 1.0:
                continue
            band = band0 if t_wstep is None or ti < t_wstep else band1
            if kind == "steps":
                tt += [float(ti), float(ti)]
            else:
                tt += [float(ti), float(ti + rng.uniform(3.0, 20.0))]
            vals += [vals[-1], level(band)]
    if t_wstep is not None:
        # the driller follows the WOB change with the torque (a step or a short ramp)
        before = [i for i, x in enumerate(tt) if x < t_wstep]
        v_before = Piecewise(tt, vals)(t_wstep - 1e-9)
        v_after = level(band1, 0.2, 0.8)
        keep = before
        tt = [tt[i] for i in keep]
        vals = [vals[i] for i in keep]
        ramp = float(rng.choice([0.0, rng.uniform(1.0, 5.0)]))
        tt += [t_wstep, t_wstep + ramp] if ramp else [t_wstep, t_wstep]
        vals += [v_before, v_after]
    top = Piecewise(tt, vals)
    start = str(rng.choice(["rest", "warm", "rotating"], p=[0.4, 0.35, 0.25]))
    warmup, omega0 = 0.0, 0.0
    if start == "warm":
        warmup = float(rng.uniform(20.0, 80.0))
    elif start == "rotating":
        omega0 = float(rng.uniform(2.0, 8.0))
    if warmup:
        top = Piecewise(np.concatenate([[0.0], top.times + warmup]), np.concatenate([[top.values[0]], top.values]))
        wob = Piecewise(np.concatenate([[0.0], wob.times + warmup]), np.concatenate([[wob.values[0]], wob.values]))
    return Case(
        name=name or f"outsider-{seed}",
        top_torque=top,
        wob=wob,
        friction=friction,
        factors=factors,
        duration=duration,
        warmup=warmup,
        omega0=omega0,
        t_start=float(rng.choice([0.0, 0.0, round(float(rng.uniform(10.0, 5000.0)), 3)])),
        rate_hz=float(rng.choice([100.0, 99.9, 100.05, 100.0])),
        jitter_s=float(rng.choice([0.0, 2e-4, 5e-4])),
        stamp_decimals=int(rng.choice([3, 4, 6])),
        noise={"speed": float(rng.uniform(0.04, 0.06)), "torque": float(rng.uniform(40.0, 60.0)),
               "wob": float(rng.uniform(400.0, 600.0))},
        torque_offset=float(rng.uniform(-100.0, 100.0)) if rng.random() < 0.5 else 0.0,
        seed=seed,
    )


def sustained(rec: "Recording", t_skip: float = 20.0) -> bool:
    """Whether the logged part stick-slips throughout.

    At least 3 breakaways in the scored part (after ``t_skip``) and at
    least 2 in its last 40 %.
    """
    c = rec.case
    t0 = c.warmup + t_skip
    t_late = c.warmup + c.duration - 0.4 * (c.duration - t_skip)
    segs = [s for s in rec.truth.segments if s[0] <= c.warmup + c.duration]
    tr = Truth(segments=segs, duration=rec.truth.duration)
    return tr.n_breakaways(t0) >= 3 and tr.n_breakaways(t_late) >= 2


def outsider_log(seed: int, max_tries: int = 20) -> "Recording":
    """A recorded random case with sustained stick–slip (redrawn until it has).

    Parameters
    ----------
    seed : int
        Seed; redraws use ``seed + 10007 k``.
    max_tries : int
        Draws before giving up.
    """
    for k in range(max_tries):
        s = seed + 10007 * k
        try:
            case = random_case(s, name=f"outsider-{seed}")
        except ValueError:
            continue
        rec = record(case)
        if sustained(rec):
            return rec
    raise RuntimeError(f"no case with sustained stick-slip after {max_tries} draws from seed {seed}")


@dataclass
class Recording:
    """A logged case: the CSV columns and the truth on the logged time stamps.

    Attributes
    ----------
    t : ndarray
        Logged time stamps [s] (clock time, as written).
    omega_top, torque_top, wob : ndarray
        Logged (noisy) channels [rad/s], [N·m], [N].
    truth : Truth
        The simulation (on simulation time).
    t_sim0 : float
        Simulation time of clock time ``case.t_start`` [s].
    case : Case
    """

    t: np.ndarray
    omega_top: np.ndarray
    torque_top: np.ndarray
    wob: np.ndarray
    truth: Truth
    t_sim0: float
    case: Case

    def truth_at(self, t_clock) -> tuple[np.ndarray, np.ndarray]:
        """True bit speed [rad/s] and stick flag at clock times ``t_clock`` [s]."""
        ts = np.asarray(t_clock, dtype=float) - self.case.t_start + self.t_sim0
        _, w_bit, stuck = self.truth.states(ts)
        return w_bit, stuck


def record(case: Case, truth: Truth | None = None) -> Recording:
    """Simulate a case (unless given) and sample it like a rig logger.

    The logger's clock runs at ``case.rate_hz`` with time-stamp jitter; each
    channel gets its own noise stream; the torque sensor reads
    ``T_r + offset + noise``.
    """
    total = case.warmup + case.duration
    if truth is None:
        truth = simulate(case.top_torque, case.wob, total + 0.05, case.friction, case.omega0)
    rng_t, rng_w, rng_q, rng_b = (np.random.default_rng([case.seed, i]) for i in range(4))
    n = int(math.floor(case.duration * case.rate_hz)) + 1
    tau = np.arange(n) / case.rate_hz + case.jitter_s * rng_t.standard_normal(n)
    tau = np.clip(tau, 0.0, None)
    tau[0] = 0.0
    stamps = np.round(case.t_start + tau, case.stamp_decimals)
    t_sim = stamps - case.t_start + case.warmup  # what the sensors saw at the written stamp
    w_top, _, _ = truth.states(t_sim)
    speed = w_top + case.noise["speed"] * rng_w.standard_normal(n)
    torque = case.top_torque.at(t_sim) + case.torque_offset + case.noise["torque"] * rng_q.standard_normal(n)
    wob = case.wob.at(t_sim) + case.noise["wob"] * rng_b.standard_normal(n)
    return Recording(t=stamps, omega_top=speed, torque_top=torque, wob=wob, truth=truth, t_sim0=case.warmup,
                     case=case)


def write_csv(rec: Recording, path: str | Path, interval: int = 1) -> Path:
    """Write the log as CSV ``t_s, omega_top_rad_s, torque_top_Nm, wob_N``.

    Parameters
    ----------
    rec : Recording
    path : str or Path
    interval : int
        Keep every ``interval``-th sample (a slower logger).
    """
    path = Path(path)
    d = rec.case.stamp_decimals
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("t_s,omega_top_rad_s,torque_top_Nm,wob_N\n")
        for i in range(0, rec.t.size, interval):
            fh.write(f"{rec.t[i]:.{d}f},{rec.omega_top[i]:.5f},{rec.torque_top[i]:.2f},{rec.wob[i]:.1f}\n")
    return path


def score(rec: Recording, t_est, omega_est, stuck_est, t_skip: float = 20.0) -> dict[str, float]:
    """RMS bit-speed error [rad/s] and stick accuracy [-] after the first ``t_skip`` seconds of the log.

    Parameters
    ----------
    rec : Recording
    t_est : array_like
        Time stamps of the estimate (clock time) [s].
    omega_est : array_like
        Estimated bit speed [rad/s].
    stuck_est : array_like of bool
        Estimated stick flag.
    t_skip : float
        Settling time not scored [s].
    """
    t_est = np.asarray(t_est, dtype=float)
    sel = t_est - rec.t[0] >= t_skip
    w_true, st_true = rec.truth_at(t_est[sel])
    err = np.asarray(omega_est, dtype=float)[sel] - w_true
    return {
        "rms_rad_s": float(np.sqrt(np.mean(err**2))),
        "stick_accuracy": float(np.mean(np.asarray(stuck_est, dtype=bool)[sel] == st_true)),
        "truth_stick_fraction": float(np.mean(st_true)),
    }
