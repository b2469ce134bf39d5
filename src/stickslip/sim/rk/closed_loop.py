"""The hybrid closed loop in the kernels: top-drive torque, derivative, sample update, switching tests.

State ``z = [x (m), inner controller states (ki), actuator states]`` (see
:mod:`stickslip.control.contract` for the equations of the loop form and
:mod:`.layout` for the vectors ``fm``, ``im`` and ``inp``).  In mode 0 (stick)
the plant matrix is the stick matrix (bit row and column zeroed), in mode ±1
(slip) the bit sees the law's slip torque ``B1 T_b``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from stickslip.sim.actuator_kernel import delayed_measurement, limited_command
from stickslip.sim.laws_kernel import _law, choose_mode, static_torque
from stickslip.sim.rk.layout import (
    ACT_BUFFER, ACT_MOTOR, ACT_U, ACT_Y, FP_CR, FP_EPS, FP_NOISE, FP_QUANT, FP_RL, FP_SG, FP_SR, FP_TAU, FP_TL,
    FP_TS, IM_A, IM_AS, IM_B, IM_B1, IM_BIT, IM_CX, IM_CZ, IM_DELAY, IM_F, IM_FP, IM_GR, IM_GU, IM_GX, IM_KI, IM_M,
    IM_MOTOR, IM_N, IM_SAMPLED, IM_SX, IM_SZ, IM_T1, IM_WRAP, IN_LAW, IN_R, IN_W,
)
from stickslip.sim.rk.tableau import TABLEAU


@njit(cache=True, inline="always")
def _slip(inp, w, d, om):
    """Slip torque [N·m] of the run's law at bit speed ``om`` in direction ``d``, weight on bit ``w``."""
    return _law(int(inp[IN_LAW]), inp, w, d, om)[0]  # the law reads inp[IN_PAR:IN_PAR + 6]


@njit(cache=True, inline="always")
def _static(inp, w):
    """Breakaway torque ``T_s`` [N·m] of the run's law at weight on bit ``w``."""
    return static_torque(int(inp[IN_LAW]), inp, w)


@njit(cache=True, inline="always")
def _row_value(fm, ox, oz, start, xs0, z, m, ki):
    """``start + c_x·x_s + c_z·z`` for the rows at ``fm[ox:]`` (plant, ``x_s[0] = xs0``) and ``fm[oz:]``."""
    acc = start + fm[ox] * xs0
    for j in range(1, m):
        acc += fm[ox + j] * z[j]
    for j in range(ki):
        acc += fm[oz + j] * z[m + j]
    return acc


@njit(cache=True)
def _torque(fm, im, z, xs0, r, inner):
    """``(applied torque, command seen by the controller)`` [N·m] in the state ``z`` at the drive value ``r``.

    The inner law is ``u_in = c_x·x_s + c_z·z + c_r r + g_sat sat((s_x·x_s + s_z·z + s_r r)/ε)``
    with ``x_s`` the plant state ``z[:m]`` and ``z[0]`` replaced by ``xs0`` (the top speed as seen).
    inner=True: the inner law's torque, as computed at a sample instant (both entries);
    inner=False: what the top drive applies (``xs0`` must be ``z[0]``).
    """
    m = im[IM_M]
    ki = im[IM_KI]
    base = m + ki
    ofp = im[IM_FP]
    wrapped = im[IM_WRAP] != 0
    if wrapped and not inner and im[IM_SAMPLED] != 0:
        cmd = z[base + ACT_U]
    else:
        cmd = _row_value(fm, im[IM_CX], im[IM_CZ], fm[ofp + FP_CR] * r, xs0, z, m, ki)
        sg = fm[ofp + FP_SG]
        if sg != 0.0:
            s = _row_value(fm, im[IM_SX], im[IM_SZ], fm[ofp + FP_SR] * r, xs0, z, m, ki) / fm[ofp + FP_EPS]
            if s > 1.0:
                s = 1.0
            elif s < -1.0:
                s = -1.0
            cmd += sg * s
        if inner or not wrapped:
            return cmd, cmd
        lim = fm[ofp + FP_TL]
        cmd = min(max(cmd, -lim), lim)
    if im[IM_MOTOR] != 0:
        return z[base + ACT_MOTOR], cmd
    return cmd, cmd


@njit(cache=True)
def _stages(fm, im, inp, y, K, h, s0, s1, mode, yst):
    """Runge–Kutta stages s0 … s1 − 1 from (y, h): ``K[s] = f(y + h Σ_{j<s} a[s, j] K[j])``.

    ``f`` is the closed-loop derivative in ``mode`` (0 stick, ±1 slip) at the inputs ``inp``::

        ẋ = A x + B u + B1 T_b,    ż = F z + g_u u_fb + G_x x_s + g_r r,    τ u̇_act = u_cmd − u_act

    written out here (one call per stage: numba pays for the array arguments of calls).  The last
    stage point is left in ``yst``; stage 0 is the derivative at y itself.
    """
    m = im[IM_M]
    ki = im[IM_KI]
    N = im[IM_N]
    bit = im[IM_BIT]
    oA = im[IM_AS] if mode == 0 else im[IM_A]
    oB = im[IM_B]
    oB1 = im[IM_B1]
    oF = im[IM_F]
    oGx = im[IM_GX]
    ogu = im[IM_GU]
    ogr = im[IM_GR]
    sampled = im[IM_SAMPLED] != 0
    motor = im[IM_MOTOR] != 0
    tau = fm[im[IM_FP] + FP_TAU]
    r = inp[IN_R]
    w = inp[IN_W]
    d = float(mode)
    for s in range(s0, s1):
        for i in range(N):
            yst[i] = 0.0
        for j in range(s):
            c = TABLEAU[s, j]
            if c != 0.0:
                for i in range(N):
                    yst[i] += c * K[j, i]
        for i in range(N):
            yst[i] = y[i] + h * yst[i]
        u, cmd = _torque(fm, im, yst, yst[0], r, False)
        G = 0.0
        if mode != 0:
            G = _slip(inp, w, d, yst[bit])
        for i in range(m):
            acc = fm[oB + i] * u + fm[oB1 + i] * G
            row = oA + i * m
            for j in range(m):
                acc += fm[row + j] * yst[j]
            K[s, i] = acc
        xs0 = yst[m + ki + ACT_Y] if sampled else yst[0]
        for i in range(ki):
            gx = oGx + i * m
            acc = fm[ogu + i] * cmd + fm[ogr + i] * r + fm[gx] * xs0
            for j in range(1, m):
                acc += fm[gx + j] * yst[j]
            fr = oF + i * ki
            for j in range(ki):
                acc += fm[fr + j] * yst[m + j]
            K[s, m + i] = acc
        for i in range(m + ki, N):
            K[s, i] = 0.0
        if motor:
            a = m + ki + ACT_MOTOR
            K[s, a] = (cmd - yst[a]) / tau


@njit(cache=True)
def _derivative(fm, im, inp, y, mode, K, yst, f):
    """``f = ż`` at y (uses row 0 of K)."""
    _stages(fm, im, inp, y, K, 0.0, 0, 1, mode, yst)
    for i in range(y.shape[0]):
        f[i] = K[0, i]


@njit(cache=True)
def _is_sample(t, Ts):
    """The sample-instant test of ``RealTopDrive.update``."""
    k = np.rint(t / Ts)
    return abs(t - k * Ts) <= 1e-9 * max(1.0, t)


@njit(cache=True)
def _update(fm, im, inp, t, z, noise, inoise):
    """Sample instant: measure, shift the delay buffer, compute and hold the limited torque.

    Returns the index of the next noise draw (-1 when the pre-drawn noise ran out).
    """
    base = im[IM_M] + im[IM_KI]
    ofp = im[IM_FP]
    y = z[0]
    sd = fm[ofp + FP_NOISE]
    if sd > 0.0:
        if inoise >= noise.shape[0]:
            return -1
        y += sd * noise[inoise]
        inoise += 1
    y = delayed_measurement(y, fm[ofp + FP_QUANT], z, base + ACT_BUFFER, im[IM_DELAY])
    z[base + ACT_Y] = y
    u = _torque(fm, im, z, y, inp[IN_R], True)[0]
    prev = z[base + ACT_U] if t > 0.0 else 0.0
    rl = fm[ofp + FP_RL]
    z[base + ACT_U] = limited_command(u, prev, rl * fm[ofp + FP_TS] if rl < np.inf else np.inf, fm[ofp + FP_TL])
    return inoise


@njit(cache=True)
def _t1(fm, im, z):
    """Reaction torque ``T1 = T1_row · x`` [N·m]."""
    o = im[IM_T1]
    acc = 0.0
    for j in range(im[IM_M]):
        acc += fm[o + j] * z[j]
    return acc


@njit(cache=True)
def _choose_mode(fm, im, inp, z, w):
    """Mode at a restart point at weight on bit ``w`` (the reference engine's ``choose_mode``)."""
    return choose_mode(z[im[IM_BIT]], _t1(fm, im, z), _static(inp, w))
