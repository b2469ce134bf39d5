r"""Contact engine: a chain with set-valued Coulomb friction at every node.

Each node ``i`` of the chain (inertia J_i, links k, c to its neighbours, local
damping d_i) rubs on the wellbore (or the rock, at the bit) with the
set-valued friction law::

    f_i = b_i(ω_i) sgn(ω_i)           ω_i ≠ 0   (slipping)
    f_i ∈ [-S_i, S_i]                  ω_i = 0   (stuck: the torque it needs stays inside the static cone)
    b_i(ω) = K_i + (S_i - K_i) exp(-(a_i (|ω| - v_i)⁺)^δ_i)    (a_i = ∞: the kinetic value once |ω| > v_i)

with static capacity S_i and kinetic torque K_i [N·m] (e.g. ``μ N r`` from
:func:`stickslip.well.nodes.node_friction`; at the bit a Karnopp law:
``S = μ_s W R``, ``K = μ_c W R``, ``a = γ_b / v_f``, ``δ = 1``; a Stribeck law:
``a = 1 / v_s`` and its exponent δ).  The threshold speed
v_i [rad/s] (default 0) keeps the static level up to |ω| = v_i: with a_i = ∞
this is the friction law of Aarsnes & Shor (2018; ``o_thres`` in their
open model), static below the threshold speed, kinetic above.

Time stepping (Moreau's implicit scheme, backward Euler on velocities and
angles, friction as an impulse ``λ = h f``)::

    (M + h C + h² K) ω⁺ + λ = M ω - h K φ + h B u,     φ⁺ = φ + h ω⁺
    λ_i ∈ h b_i(ω_i) Sgn(ω_i⁺)

A node that ends the step at rest may hold up to its static capacity S_i; a
slipping node feels ``b_i`` at its speed at the start of the step (so the
velocity weakening is lagged by one step).  The step is solved exactly: the matrix is tridiagonal and an
M-matrix, and the primal–dual active-set method (a semismooth Newton method,
Hintermüller, Ito & Kunisch 2003, SIAM J. Optim. 13: 865) finds the stuck set
and the slip directions in a few tridiagonal (Thomas) solves of O(n) each,
starting from the previous step's sets.  Stuck nodes hold ω = 0 exactly.
First order in h; the top drive's torque is evaluated at the start of the
step (open-loop schedule or a linear controller of
:class:`~stickslip.control.contract.LoopForm`, whose states advance by
backward Euler).

Schedules act at step boundaries: the drive schedule (reference speed or
open-loop torque) and a :class:`FrictionSchedule` (the node friction at each
WOB of a WOB schedule) take their new value from the first step that starts at
or after a switching time.  A realistic top drive around the law (``[actuator]``,
``LoopForm.wrapped``; :class:`~stickslip.sim.actuator.RealTopDrive`) acts at
step boundaries too: its sample instants must be step boundaries (the step
divides the sample time, :func:`steps_per_sample`), where the sensor is read
(seeded noise, the same draws as ``RealTopDrive``; quantisation; the delay
buffer), the law computed on the held measurement, its rate and size limited
and the command held (zero-order hold); between samples the inner states see
the held measurement and command.  The motor lag ``τ u̇_act = u_cmd − u_act``
is integrated exactly over each step with the command held, and the step's
impulse is ``h`` times the lagged torque's mean over the step, so no step-size
limit comes from a small τ.

State vector of the outputs: node speeds ω [rad/s]; the plant state the
controller reads is the paper's ``[ω_1 … ω_n, φ_1 − φ_2, …]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from stickslip.errors import StickslipInputError
from stickslip.sim.actuator_kernel import delayed_measurement, limited_command

#: Event kinds in :attr:`ContactResult.events`.
EVENT_KINDS = ("slip", "stick", "reverse")
#: What :func:`simulate_contact` records on the output grid: every node, or the top and bit nodes.
RECORDS = ("all", "ends")
_MAX_PDAS = 200


@dataclass(frozen=True)
class ContactString:
    """A chain with friction at every node (SI units).

    Parameters
    ----------
    J : ndarray, shape (n,)
        Node inertias [kg·m²].
    k, c : ndarray, shape (n - 1,)
        Link stiffnesses [N·m/rad] and link dampers [N·m·s/rad].
    d : ndarray, shape (n,)
        Local dampers [N·m·s/rad].
    static, kinetic : ndarray, shape (n,)
        Static capacity S_i and kinetic torque K_i [N·m] (``0 <= K_i <= S_i``).
    decay : ndarray, shape (n,), optional
        Rate a_i [s/rad] of the fall from S_i to K_i with speed (``inf``: at once).
    threshold : ndarray, shape (n,), optional
        Speed v_i [rad/s] up to which a slipping node keeps the static level S_i (default 0).
    power : ndarray, shape (n,), optional
        Exponent δ_i of the fall, ``exp(-(a_i (|ω| - v_i)⁺)^δ_i)`` (the Stribeck curve's shape factor,
        Armstrong-Hélouvry, Dupont & Canudas de Wit 1994, Automatica 30: 1083; default 1, exponential) [-].
    """

    J: np.ndarray
    k: np.ndarray
    c: np.ndarray
    d: np.ndarray
    static: np.ndarray
    kinetic: np.ndarray
    decay: np.ndarray | None = None
    threshold: np.ndarray | None = None
    power: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = np.asarray(self.J).size
        for key, size in (("J", n), ("k", n - 1), ("c", n - 1), ("d", n), ("static", n), ("kinetic", n)):
            value = np.asarray(getattr(self, key), dtype=float)
            if value.shape != (size,) or not np.all(np.isfinite(value)) or np.any(value < 0):
                raise StickslipInputError(f"contact.{key}: needs {size} finite values >= 0, got {value.tolist()}")
            object.__setattr__(self, key, value)
        if np.any(self.J <= 0):
            raise StickslipInputError(f"contact.J: must be > 0, got {self.J.tolist()}")
        if np.any(self.kinetic > self.static):
            raise StickslipInputError("contact.kinetic: must not exceed the static capacity")
        decay = np.full(n, np.inf) if self.decay is None else np.asarray(self.decay, dtype=float)
        if decay.shape != (n,) or np.any(decay < 0) or np.any(np.isnan(decay)):
            raise StickslipInputError(f"contact.decay: needs {n} values >= 0, got {decay.tolist()}")
        object.__setattr__(self, "decay", decay)
        thr = np.zeros(n) if self.threshold is None else np.broadcast_to(np.asarray(self.threshold, dtype=float), (n,))
        if not np.all(np.isfinite(thr)) or np.any(thr < 0):
            raise StickslipInputError(f"contact.threshold: needs {n} finite values >= 0, got {np.asarray(thr).tolist()}")
        object.__setattr__(self, "threshold", np.array(thr, dtype=float))
        power = np.ones(n) if self.power is None else np.broadcast_to(np.asarray(self.power, dtype=float), (n,))
        if not np.all(np.isfinite(power)) or np.any(power <= 0):
            raise StickslipInputError(f"contact.power: needs {n} finite values > 0, got {np.asarray(power).tolist()}")
        object.__setattr__(self, "power", np.array(power, dtype=float))

    @property
    def n(self) -> int:
        """Number of nodes."""
        return self.J.size

    @classmethod
    def from_string(cls, string, static, kinetic, decay=None, threshold=None, power=None) -> "ContactString":
        """From a :class:`~stickslip.model.drillstring.Drillstring` and per-node friction [N·m]."""
        return cls(J=string.J, k=string.k, c=string.c, d=string.d, static=static, kinetic=kinetic, decay=decay,
                   threshold=threshold, power=power)


@dataclass
class ContactResult:
    """Output of :func:`simulate_contact`.

    Attributes
    ----------
    t : ndarray, shape (p,)
        Output times [s].
    omega : ndarray, shape (p, n)
        Node speeds [rad/s] (``record="ends"``: shape (p, 2), the top node and the bit node).
    phi : ndarray, shape (p, n) or None
        Node angles [rad] (``phi0`` at the start; None with ``record="ends"``).
    torque_top : ndarray, shape (p,)
        Top-drive torque [N·m] applied over the step that starts at each time.
    events : list of (float, int, str)
        ``(t [s], node, kind)``: ``"slip"`` (a stuck node starts to move), ``"stick"`` (it stops
        and stays at rest), ``"reverse"`` (the speed changed sign within a step, or the node was at rest
        for a single step only: it passed through zero),
        timed at the end of the step in which the state changed.
    iterations : dict
        Active-set iterations per step: ``mean``, ``max``.
    z : ndarray, shape (p, k)
        Controller states on the output grid.
    """

    t: np.ndarray
    omega: np.ndarray
    torque_top: np.ndarray
    events: list
    iterations: dict
    phi: np.ndarray | None = None
    z: np.ndarray | None = None


@njit(cache=True)
def _factor(a_diag, a_off, state, lower, cp, inv):  # pragma: no cover - compiled
    """Thomas factorisation of the step matrix with the stuck rows (state 0) replaced by identity rows.

    Stores the sub-diagonal ``lower``, the eliminated super-diagonal ``cp`` and the inverse pivots
    ``inv``; O(n), no pivoting (the matrix is strictly diagonally dominant).
    """
    n = a_diag.size
    for i in range(n):
        stuck = state[i] == 0
        d = 1.0 if stuck else a_diag[i]
        up = 0.0 if (stuck or i == n - 1) else a_off[i]
        lo = 0.0 if (stuck or i == 0) else a_off[i - 1]
        if i > 0:
            lower[i - 1] = lo
            d -= lo * cp[i - 1]
        inv[i] = 1.0 / d
        cp[i] = up * inv[i]


@njit(cache=True)
def _solve(lower, cp, inv, q, slide, state, out):  # pragma: no cover - compiled
    """Forward and back substitution with a :func:`_factor` factorisation.

    The right-hand side is built on the fly: 0 for a stuck node, ``q_i - state_i slide_i`` otherwise.
    """
    n = q.size
    out[0] = (0.0 if state[0] == 0 else q[0] - state[0] * slide[0]) * inv[0]
    for i in range(1, n):
        rhs = 0.0 if state[i] == 0 else q[i] - state[i] * slide[i]
        out[i] = (rhs - lower[i - 1] * out[i - 1]) * inv[i]
    for i in range(n - 2, -1, -1):
        out[i] -= cp[i] * out[i + 1]


@njit(cache=True)
def _step(a_diag, a_off, q, slide, stick, state, v, lam, work, valid):  # pragma: no cover - compiled
    """One implicit friction step by active sets: A v + λ = q with, per node,

    stuck (state 0): v_i = 0 while |λ_i| <= stick_i;  slipping (state ±1): λ_i = ±slide_i, sign(v_i) = state.

    ``state`` (−1, 0, +1 per node) is the initial guess and is updated.  A slipping
    node whose speed would change sign is tried stuck; a stuck node whose needed
    impulse leaves the static cone slips in its direction.  The factorisation in
    ``work`` is reused while ``valid[0]`` says the stuck set has not changed since it was made.
    Returns the number of tridiagonal solves (negative when the sets kept changing).
    """
    n = q.size
    lower, cp, inv = work[0], work[1], work[2]
    for it in range(1, _MAX_PDAS + 1):
        if valid[0] == 0:
            _factor(a_diag, a_off, state, lower, cp, inv)
            valid[0] = 1
        _solve(lower, cp, inv, q, slide, state, v)
        changed = False
        for i in range(n):
            if state[i] == 0:
                v[i] = 0.0
                av = 0.0
                if i > 0:
                    av += a_off[i - 1] * v[i - 1]
                if i < n - 1:
                    av += a_off[i] * v[i + 1]
                lam[i] = q[i] - av
                if abs(lam[i]) > stick[i]:
                    state[i] = 1 if lam[i] > 0 else -1
                    changed = True
            else:
                lam[i] = state[i] * slide[i]
                if v[i] * state[i] < 0.0:
                    state[i] = 0
                    changed = True
        if not changed:
            return it
        valid[0] = 0
    return -_MAX_PDAS


@njit(cache=True, inline="always")
def _plant_value(i, n, v, phi):  # pragma: no cover - compiled
    """Entry ``i`` of the plant state ``[ω_1 … ω_n, φ_1 − φ_2, …]``."""
    return v[i] if i < n else phi[i - n] - phi[i - n + 1]


@njit(cache=True, inline="always")
def _seen_value(i, n, v, phi, y0):  # pragma: no cover - compiled
    """Entry ``i`` of the plant state as the controller sees it (``y0`` in place of the top speed)."""
    return y0 if i == 0 else _plant_value(i, n, v, phi)


@njit(cache=True, inline="always")
def _law(r, y0, v, phi, z, ctrl_i, ctrl_f, cr):  # pragma: no cover - compiled
    """The inner law ``u_in = c_x·x_s + c_z·z + c_r r + g_sat sat((s_x·x_s + s_z·z + s_r r) / ε)`` [N·m]."""
    cx_idx, _gx_row, _gx_idx, sx_idx = ctrl_i
    cx_val, ctrl_z, _g_u, _g_r, _gx_val, sx_val, sz, sat = ctrl_f
    n = v.size
    u = cr * r
    for m in range(cx_idx.size):
        u += cx_val[m] * _seen_value(cx_idx[m], n, v, phi, y0)
    for j in range(ctrl_z.size):
        u += ctrl_z[j] * z[j]
    if sat[0] != 0.0:  # sliding mode: g_sat sat((s_x x + s_z z + s_r r) / eps)
        sv = sat[1] * r
        for m in range(sx_idx.size):
            sv += sx_val[m] * _seen_value(sx_idx[m], n, v, phi, y0)
        for j in range(sz.size):
            sv += sz[j] * z[j]
        sv /= sat[2]
        u += sat[0] * max(-1.0, min(1.0, sv))
    return u


@njit(cache=True)
def _sample(step, r, v, phi, z, ctrl_i, ctrl_f, cr, act_i, act_f, noise, k_noise):  # pragma: no cover - compiled
    """A sample instant of the realistic top drive (``RealTopDrive.update``): read the sensor (noise,
    quantisation), shift the delay buffer, compute the inner law on the held measurement, limit its rate
    and size and hold it.  ``z = [inner…, y_held, u_held, u_act, buffer…]``; returns the next noise index."""
    nz = act_i[5]
    y = v[0]
    if act_f[0] > 0.0:
        y += act_f[0] * noise[min(k_noise, noise.size - 1)]
        k_noise += 1
    y = delayed_measurement(y, act_f[1], z, nz + 3, act_i[3])
    z[nz] = y
    u = _law(r, y, v, phi, z, ctrl_i, ctrl_f, cr)
    prev = z[nz + 1] if step > 0 else 0.0
    z[nz + 1] = limited_command(u, prev, act_f[3] * act_f[4] if act_f[3] < np.inf else np.inf, act_f[2])
    return k_noise


@njit(cache=True, inline="always")
def _drive(step, h, r, v, phi, z, ctrl, act, k_noise, u_out):  # pragma: no cover
    """The top-drive torque over one step: ``u_out = [applied torque (its mean over the step), command the
    controller is told about, top speed it sees, motor torque at the start of the step]``; the actuator's
    held values (at a sample instant) and its motor state (to the end of the step) advance.
    ``ctrl = (ctrl_i, ctrl_f, cr)`` the controller, ``act = (act_i, act_f, noise)`` the actuator (as
    :func:`_run` takes them).  Returns the next noise index."""
    ctrl_i, ctrl_f, cr = ctrl
    act_i, act_f, noise = act
    wrapped, sampled, every_sample, motor, nz = act_i[0], act_i[1], act_i[2], act_i[4], act_i[5]
    y0 = v[0]
    if wrapped == 0:
        cmd = _law(r, y0, v, phi, z, ctrl_i, ctrl_f, cr)
        u_out[0], u_out[1], u_out[2] = cmd, cmd, y0
        return k_noise
    if sampled != 0:
        if step % every_sample == 0:
            k_noise = _sample(step, r, v, phi, z, ctrl_i, ctrl_f, cr, act_i, act_f, noise, k_noise)
        cmd = z[nz + 1]
        y0 = z[nz]
    else:
        cmd = min(max(_law(r, y0, v, phi, z, ctrl_i, ctrl_f, cr), -act_f[2]), act_f[2])
    applied = cmd
    if motor != 0:  # τ u̇_act = u_cmd − u_act, exact over the step with the command held
        tau = act_f[5]
        e = math.exp(-h / tau)
        gap = z[nz + 2] - cmd
        u_out[3] = z[nz + 2]
        applied = cmd + gap * (tau / h) * (1.0 - e)
        z[nz + 2] = cmd + gap * e
    u_out[0], u_out[1], u_out[2] = applied, cmd, y0
    return k_noise


@njit(cache=True, inline="always")
def _record(out_i, rec, v, phi, z, out_v, out_phi, out_z):  # pragma: no cover - compiled
    """Write grid point ``out_i``: the speeds of the nodes ``rec``, the angles of every node when ``out_phi`` has
    a column per node (none when it has zero columns) and the top-drive states."""
    for m in range(rec.size):
        out_v[out_i, m] = v[rec[m]]
    if out_phi.shape[1] == v.size:
        for i in range(v.size):
            out_phi[out_i, i] = phi[i]
    for j in range(z.size):
        out_z[out_i, j] = z[j]


@njit(cache=True)
def _run(chain, ctrl_i, ctrl_f, P, sched, fsched, act, params, counts, state0, out, events):  # pragma: no cover
    """Time-step the chain; returns (events written, total iterations, max iterations, status).

    Packed arguments: ``chain = (J, k, c, d, S, K, decay, threshold, power)`` (S and K are overwritten from
    ``fsched`` at its switching times); the controller as sparse entries
    ``ctrl_i = (cx_idx, gx_row, gx_idx, sx_idx)``, ``ctrl_f = (cx_val, cz, g_u, g_r, gx_val, sx_val, sz, sat)``
    and ``P = (I - h F)^-1``; ``sched = (times, values)`` of the drive; ``fsched = (times, S rows, K rows)``
    of the friction (WOB schedule); ``act = (act_i, act_f, noise)`` the realistic top drive
    (:func:`_actuator`); ``params = [h, cr]``; ``counts = [steps, every]``; ``state0 = (v, phi, z)``
    (updated in place; ``z`` all top-drive states); ``out = (recorded nodes, speeds of those nodes, torques,
    angles, top states)`` (the angles of every node, or none: zero columns; see :func:`_record`);
    ``events = (t, node, kind)`` buffers.
    """
    J, k, c, d, S, K, decay, thr, power = chain
    _cx_idx, gx_row, gx_idx, _sx_idx = ctrl_i
    _cx_val, _ctrl_z, g_u, g_r, gx_val, _sx_val, _sz, _sat = ctrl_f
    sched_t, sched_v = sched
    f_t, f_S, f_K = fsched
    act_i, act_f, noise = act
    h, cr = params[0], params[1]
    steps, every = counts[0], counts[1]
    v, phi, z = state0
    rec, out_v, out_u, out_phi, out_z = out
    ev_t, ev_node, ev_kind = events
    n = J.size
    nz = g_u.size
    a_diag = J + h * d
    a_off = np.zeros(max(n - 1, 1))
    for i in range(n - 1):
        s = h * c[i] + h * h * k[i]
        a_diag[i] += s
        a_diag[i + 1] += s
        a_off[i] = -s
    q = np.zeros(n)
    slide = np.zeros(n)
    stick = np.zeros(n)
    lam = np.zeros(n)
    vnew = np.zeros(n)
    state = np.zeros(n, dtype=np.int64)
    valid = np.zeros(1, dtype=np.int64)  # no factorisation yet
    for i in range(n):
        state[i] = 0 if v[i] == 0.0 else (1 if v[i] > 0 else -1)
    work = np.zeros((3, n))
    last_stick = np.full(n, -1, dtype=np.int64)  # event index of each node's latest stick
    stick_step = np.full(n, -10, dtype=np.int64)
    zrhs = np.zeros(nz)
    xs = np.zeros(gx_idx.size)
    drive = np.zeros(4)
    sharp = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        sharp[i] = math.isinf(decay[i])
    n_ev = 0
    total = 0
    worst = 0
    status = 0
    seg = 0
    fseg = 0
    k_noise = 0
    out_i = 0
    for step in range(steps):
        t = step * h
        while seg + 1 < sched_t.size and sched_t[seg + 1] <= t + 1e-12 * h:
            seg += 1
        if fseg + 1 < f_t.size and f_t[fseg + 1] <= t + 1e-12 * h:
            while fseg + 1 < f_t.size and f_t[fseg + 1] <= t + 1e-12 * h:
                fseg += 1
            for i in range(n):
                S[i] = f_S[fseg, i]
                K[i] = f_K[fseg, i]
        r = sched_v[seg]
        k_noise = _drive(step, h, r, v, phi, z, (ctrl_i, ctrl_f, cr), act, k_noise, drive)
        u = drive[0]
        for m in range(gx_idx.size):
            xs[m] = _seen_value(gx_idx[m], n, v, phi, drive[2])
        if step % every == 0:
            _record(out_i, rec, v, phi, z, out_v, out_phi, out_z)
            if act_i[4] != 0:
                out_z[out_i, nz + 2] = drive[3]  # the motor torque at t, not at t + h
            out_u[out_i] = u
            out_i += 1
        for i in range(n):
            kphi = 0.0
            if i > 0:
                kphi += k[i - 1] * (phi[i] - phi[i - 1])
            if i < n - 1:
                kphi += k[i] * (phi[i] - phi[i + 1])
            q[i] = J[i] * v[i] - h * kphi
            excess = abs(v[i]) - thr[i]
            if excess <= 0.0:
                b = S[i]
            elif sharp[i]:
                b = K[i]
            else:
                x = decay[i] * excess
                if power[i] != 1.0:
                    x = x ** power[i]
                b = K[i] + (S[i] - K[i]) * math.exp(-x)
            slide[i] = h * b
            stick[i] = h * S[i]
        q[0] += h * u
        it = _step(a_diag, a_off, q, slide, stick, state, vnew, lam, work, valid)
        if it < 0:
            status = 1
            it = -it
        total += it
        worst = max(worst, it)
        for i in range(n):
            was_stuck = v[i] == 0.0
            now_stuck = state[i] == 0
            if was_stuck and not now_stuck and stick_step[i] == step - 1 and last_stick[i] >= 0:
                ev_kind[last_stick[i]] = 2  # stuck for a single step: the node only passed through zero
                last_stick[i] = -1
            elif not was_stuck and not now_stuck and v[i] * vnew[i] < 0.0 and n_ev < ev_t.size:
                ev_t[n_ev] = t + h  # passed through zero within the step
                ev_node[n_ev] = i
                ev_kind[n_ev] = 2
                n_ev += 1
            elif was_stuck != now_stuck and n_ev < ev_t.size:
                ev_t[n_ev] = t + h
                ev_node[n_ev] = i
                ev_kind[n_ev] = 1 if now_stuck else 0
                if now_stuck:
                    last_stick[i] = n_ev
                    stick_step[i] = step
                n_ev += 1
            v[i] = 0.0 if now_stuck else vnew[i]
            phi[i] += h * v[i]
        if nz > 0:
            for j in range(nz):
                zrhs[j] = z[j] + h * (g_u[j] * drive[1] + g_r[j] * r)
            for m in range(gx_idx.size):  # G_x x with the plant state of the start of the step
                zrhs[gx_row[m]] += h * gx_val[m] * xs[m]
            for j in range(nz):
                zz = 0.0
                for m in range(nz):
                    zz += P[j, m] * zrhs[m]
                z[j] = zz
    if out_i < out_u.size:
        _record(out_i, rec, v, phi, z, out_v, out_phi, out_z)
        out_u[out_i] = out_u[out_i - 1] if out_i > 0 else 0.0
    return n_ev, total, worst, status


def torque_form(schedule):
    """The :class:`~stickslip.control.contract.LoopForm` of an open-loop torque schedule (no states)."""
    from stickslip.control.contract import LoopForm

    def empty(*shape):
        return np.zeros(shape)

    return LoopForm(kind="torque", n_inner=0, cx=empty(0), cz=empty(0), cr=1.0, sat_gain=0.0, sx=empty(0),
                    sz=empty(0), sr=0.0, eps=1.0, F=empty(0, 0), g_u=empty(0), G_x=empty(0, 0), g_r=empty(0),
                    schedule=schedule)


def _controller(form, m: int):
    """Packed arrays of the inner law of a torque, linear or sliding-mode LoopForm."""
    nz = int(form.n_inner)
    cx = np.zeros(m) if np.size(form.cx) == 0 else np.asarray(form.cx, dtype=float)
    if cx.shape != (m,):
        raise StickslipInputError(f"contact engine: the controller expects {cx.size} plant states, the chain has {m}")
    F = np.asarray(form.F, dtype=float).reshape(nz, nz)
    G_x = np.asarray(form.G_x, dtype=float).reshape(nz, m) if nz else np.zeros((0, m))
    sat = float(form.sat_gain)
    sx = np.asarray(form.sx, dtype=float).reshape(-1) if sat else np.zeros(m)
    return {
        "cx": cx, "cz": np.asarray(form.cz, dtype=float).reshape(nz), "cr": float(form.cr), "F": F,
        "g_u": np.asarray(form.g_u, dtype=float).reshape(nz), "G_x": G_x,
        "g_r": np.asarray(form.g_r, dtype=float).reshape(nz),
        "sx": sx if sx.size == m else np.zeros(m),
        "sz": np.asarray(form.sz, dtype=float).reshape(nz) if sat and np.size(form.sz) == nz else np.zeros(nz),
        "sat": np.array([sat, float(form.sr) if sat else 0.0, float(form.eps) if sat else 1.0]),
    }


def steps_per_sample(sample_time: float, h: float) -> int:
    """Whole time steps ``h`` in one controller period (the sample instants must be step boundaries).

    Raises
    ------
    StickslipInputError
        ``sample_time`` is not a whole multiple of ``h`` (within 1e-9 relative).
    """
    count = max(1, int(round(sample_time / h)))
    if abs(count * h - sample_time) > 1e-9 * sample_time:
        raise StickslipInputError(f"actuator.sample_time: the contact engine needs a whole number of time steps "
                                  f"({h:g} s) per sample, got {sample_time:g} s")
    return count


def _actuator(form, h: float, steps: int):
    """``(act_i, act_f, noise)`` of the realistic top drive around the inner law (all zero when there is none).

    ``act_i = [wrapped, sampled, steps per sample, delay samples, motor lag, inner states]``,
    ``act_f = [noise std, quantisation, torque limit, rate limit, sample time, motor time constant]``; the
    noise draws are ``RealTopDrive``'s (``numpy.random.default_rng(seed)``, one per sample instant, in order).
    """
    nz = int(form.n_inner)
    act_i = np.zeros(6, dtype=np.int64)
    act_f = np.array([0.0, 0.0, np.inf, np.inf, 0.0, 0.0])
    act_i[5] = nz
    noise = np.zeros(1)
    if not form.wrapped:
        return act_i, act_f, noise
    sampled = float(form.sample_time) > 0
    every = steps_per_sample(float(form.sample_time), h) if sampled else 1
    act_i[:5] = 1, int(sampled), every, int(form.delay_steps), int(float(form.motor_tau) > 0)
    act_f[:] = (float(form.noise_std), float(form.quantisation), float(form.torque_limit), float(form.rate_limit),
                float(form.sample_time), float(form.motor_tau))
    if sampled and form.noise_std > 0:
        noise = np.random.default_rng(int(form.seed)).standard_normal(steps // every + 2)
    return act_i, act_f, noise


@dataclass(frozen=True)
class FrictionSchedule:
    """Node friction that switches at given times (e.g. the bit's with a WOB schedule).

    Attributes
    ----------
    times : ndarray, shape (s,)
        Switching times [s], starting at 0.
    static, kinetic : ndarray, shape (s, n)
        Static capacity and kinetic torque of every node [N·m] from each switching time on.
    """

    times: np.ndarray
    static: np.ndarray
    kinetic: np.ndarray


def simulate_contact(cs: ContactString, form, duration: float, dt: float = 1e-3, dt_out: float | None = None,
                     omega0: float | np.ndarray = 0.0, z0: np.ndarray | None = None,
                     max_events: int = 100_000, friction: FrictionSchedule | None = None,
                     phi0: np.ndarray | None = None, record: str = "all") -> ContactResult:
    """Simulate the chain with friction at every node by implicit time stepping.

    Parameters
    ----------
    cs : ContactString
        The chain and its friction.
    form : LoopForm
        The top drive (``top.loop_form(plant)``, or :func:`torque_form` for a schedule); a realistic top drive
        (``form.wrapped``) acts at the step boundaries: its sample time must be a whole number of steps.
    duration : float
        Simulated time [s].
    dt : float
        Time step h [s].
    dt_out : float, optional
        Output step [s], a whole multiple of ``dt`` (default ``dt``).
    omega0 : float or ndarray
        Initial node speeds [rad/s].
    z0 : ndarray, optional
        Initial top-drive states (default zeros): the inner controller's, then a realistic top drive's
        ``[y_held, u_held, u_act, delay buffer…]``.
    max_events : int
        Size of the event buffer.
    friction : FrictionSchedule, optional
        Node friction switching in time (replaces ``cs.static`` / ``cs.kinetic`` from each of its times on;
        its first row is used from t = 0).  A switching time between steps acts from the next step.
    phi0 : ndarray, optional
        Initial node angles [rad] (default 0: springs relaxed); only their differences, the twists, act.
    record : {"all", "ends"}
        What the output grid holds: ``"all"``, the speed and angle of every node; ``"ends"``, the speeds of
        the top node and the bit node only (``omega`` of shape ``(p, 2)``, ``phi`` None) — what the batch
        metrics read, without the ``2 p n`` node values.  The run itself (steps, events, torque, top-drive
        states) is the same arithmetic either way.

    Returns
    -------
    ContactResult
    """
    n = cs.n
    if record not in RECORDS:
        raise StickslipInputError(f"record: must be one of {', '.join(RECORDS)}, got {record!r}")
    ctrl = _controller(form, 2 * n - 1)
    nz = ctrl["cz"].size
    h = float(dt)
    steps = int(round(duration / h))
    every = max(1, int(round((dt_out or h) / h)))
    if steps < 1 or abs(steps * h - duration) > 1e-9 * max(duration, 1.0):
        raise StickslipInputError(f"dt: must divide the duration ({duration:g} s), got {dt!r}")
    if abs(every * h - (dt_out or h)) > 1e-9 * h or steps % every:
        raise StickslipInputError(f"dt_out: must be a whole multiple of dt ({h:g} s) dividing the duration, got {dt_out!r}")
    act = _actuator(form, h, steps)
    n_top = max(nz, int(form.n_states)) if form.wrapped else nz
    P = np.linalg.inv(np.eye(nz) - h * ctrl["F"]) if nz else np.zeros((0, 0))
    sched = form.schedule
    v = np.broadcast_to(np.asarray(omega0, dtype=float), (n,)).copy()
    phi = np.zeros(n) if phi0 is None else np.asarray(phi0, dtype=float).reshape(n).copy()
    z = np.zeros(n_top) if z0 is None else np.asarray(z0, dtype=float).copy()
    if z.shape != (n_top,):
        raise StickslipInputError(f"z0: the top drive has {n_top} states, got {z.size}")
    if friction is None:
        f_t, f_S, f_K = np.zeros(1), cs.static[None, :].copy(), cs.kinetic[None, :].copy()
    else:
        f_t = np.asarray(friction.times, dtype=float)
        f_S = np.ascontiguousarray(friction.static, dtype=float)
        f_K = np.ascontiguousarray(friction.kinetic, dtype=float)
        if f_S.shape != (f_t.size, n) or f_K.shape != f_S.shape or f_t[0] != 0.0:
            raise StickslipInputError(f"friction: needs rows of {n} node values per switching time from t = 0")
    points = steps // every + 1
    rec = np.arange(n, dtype=np.int64) if record == "all" else np.array([0, n - 1], dtype=np.int64)
    out_v = np.zeros((points, rec.size))
    out_u = np.zeros(points)
    ev_t = np.zeros(max_events)
    ev_node = np.zeros(max_events, dtype=np.int64)
    ev_kind = np.zeros(max_events, dtype=np.int64)
    cx_idx = np.flatnonzero(ctrl["cx"])
    gx_row, gx_idx = np.nonzero(ctrl["G_x"])
    sx_idx = np.flatnonzero(ctrl["sx"])
    out_phi = np.zeros((points, n if record == "all" else 0))
    out_z = np.zeros((points, n_top))
    n_ev, total, worst, status = _run(
        (cs.J, cs.k, cs.c, cs.d, f_S[0].copy(), f_K[0].copy(), cs.decay, cs.threshold, cs.power),
        (cx_idx.astype(np.int64), gx_row.astype(np.int64), gx_idx.astype(np.int64), sx_idx.astype(np.int64)),
        (ctrl["cx"][cx_idx], ctrl["cz"], ctrl["g_u"], ctrl["g_r"], ctrl["G_x"][gx_row, gx_idx], ctrl["sx"][sx_idx],
         ctrl["sz"], ctrl["sat"]), P,
        (np.asarray(sched.times, dtype=float), np.asarray(sched.values, dtype=float)), (f_t, f_S, f_K), act,
        np.array([h, ctrl["cr"]]), np.array([steps, every], dtype=np.int64), (v, phi, z),
        (rec, out_v, out_u, out_phi, out_z),
        (ev_t, ev_node, ev_kind))
    events = [(float(ev_t[i]), int(ev_node[i]), EVENT_KINDS[int(ev_kind[i])]) for i in range(n_ev)]
    return ContactResult(
        t=np.arange(points) * every * h, omega=out_v, torque_top=out_u, events=events,
        phi=out_phi if record == "all" else None, z=out_z,
        iterations={"mean": total / steps, "max": int(worst), "converged": status == 0},
    )


__all__ = ["ContactResult", "ContactString", "EVENT_KINDS", "FrictionSchedule", "RECORDS", "simulate_contact",
           "steps_per_sample", "torque_form"]
