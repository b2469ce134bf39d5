r"""Bounds that let a batch run skip the interior metric points of a long step.

A batch run needs only its metrics (:data:`~stickslip.sim.common.METRIC_NAMES`): maxima, minima, a mean
and the last point outside the settling band of two channels on the output grid.  Inside a long step of
level ``j`` the ``cnt = 2^(a−j) − 1`` interior points of channel ``c`` (bit speed, top torque) are

.. math::  v_i = b_c + \sum_l C_{l,c,i}\,x_l, \qquad x = (\operatorname{Re}\xi, \operatorname{Im}\xi, r, g),

(:func:`~stickslip.sim.modal.prepare._metric_table`), O(N) each.  Once the loop has nearly settled, none of
those points can change a maximum or a minimum, so they need not be computed: write ``ξ = ξ* + δ`` and
``g_q = ḡ + γ_q`` around the equilibrium ``ξ*_k = −(β_{r,k} r + β_{d,k} ḡ)/λ_k`` of the step's forcing held
at ``(r, ḡ)``.  The equilibrium's output is the same at every point, ``v* = b_c + C_{·,c,i_0}·x*``, so

.. math::  |v_i − v^*| \le B = \sum_k \bigl(A_k |\mathrm{Re}\,\delta_k| + A_{N+k} |\mathrm{Im}\,\delta_k|\bigr)
           + \sum_q A_{2N+1+q} |\gamma_q| + m,

with ``A_l = max_i |C_{l,c,i}|`` over the level's points (valid for any eigenvalue, stable or not) and a
margin ``m`` for the rounding of the tables (the largest deviation of ``C_i·x*`` from ``C_{i_0}·x*``
measured here, per unit ``r`` and ``ḡ``, times :data:`MARGIN_SAFETY`) and of the kernel's own sums.  The
top torque's points are skipped when ``|v*| + B`` is below the peak |torque| so far; the bit speed's when
``v* ± B`` can neither raise the peak or the second half's maximum nor lower its minimum, and lies wholly
inside or wholly outside the 2 % settling band (the last point outside is then known).  A skipped block is
folded into the metrics without its points: their second-half sum from suffix sums of the table
(``S_{l,i} = Σ_{i' ≥ i} C_{l,0,i'}`` within the level's block), O(N).  The metrics are those of the
point-by-point evaluation: the maxima, minima and the settling time exactly (the bound only decides which
points are computed), the mean to rounding.  The kernel counts the points it computed
(``batch_metrics(..., return_info=True)``, column ``n_points_computed``); on the paper's closed loop about
a third of them, on a 35-element field string a tenth (``tests/sim/test_metric_bounds.py``).

A mode table with an eigenvalue at (numerically) zero has no such equilibrium (the closed stick loop's
integrator, an open loop's rigid-body mode): its points are always evaluated, unless the channel reads
neither the state nor the forcing (an open loop's top torque is its input at every point).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numba import njit

from stickslip.sim.modal.constants import NU, TAB_SLIP, Tables

#: Factor on the measured table rounding of the equilibrium's output (the margin ``m``).
MARGIN_SAFETY = 16.0
#: Relative rounding margin of the kernel's sums ``Σ_l C_l x_l`` (per unit of ``Σ_l A_l |x_l|``).
SUM_ROUNDING = 64.0 * np.finfo(float).eps
#: A mode table bounds its blocks only when every ``|λ_k| >= ZERO_MODE · max |λ|``.
ZERO_MODE = 1e-10


def skip_tables(lam: np.ndarray, nr: np.ndarray, beta_r: np.ndarray, beta_d: np.ndarray, C: np.ndarray,
                int_start: np.ndarray, a: int) -> dict[str, np.ndarray]:
    """The tables of the bound: equilibrium directions, coefficient maxima, margins and suffix sums.

    Parameters
    ----------
    lam, beta_r, beta_d : complex arrays (2, N)
        Eigenvalues [1/s] and modal inputs of r and of the friction torque per mode table.
    nr : int array (2,)
        Modes of each table.
    C : array (2, 2N + 1 + NU, 2, n_int)
        The interior metric tables (:func:`~stickslip.sim.modal.prepare._metric_table`).
    int_start : int array (J + 1,)
        First interior point of each level; level ``j < a`` has ``2^(a−j) − 1``.
    a : int
        Levels with interior points.

    Returns
    -------
    dict
        ``xeq`` (2, 2, N) complex: ``ξ*`` per unit r ([s, 0]) and per unit ḡ ([s, 1]);
        ``Cabs`` (2, L, 2, max(a, 1)): ``A_l`` per channel and level; ``eq_marg`` (2, 2, 2): margin per
        unit ``|r|`` and ``|ḡ|`` per table and channel; ``eq_ok`` (2, 2) int: the channel's blocks of the table
        are bounded (the table has an equilibrium, or the channel is a constant);
        ``Csuf`` (2, L, n_int): suffix sums of the bit-speed channel within each level's block.
    """
    n_s, L, n_c, n_int = C.shape
    N = lam.shape[1]
    xeq = np.zeros((n_s, 2, N), complex)
    Cabs = np.zeros((n_s, L, n_c, max(a, 1)))
    eq_marg = np.zeros((n_s, n_c, 2))
    eq_ok = np.zeros((n_s, n_c), np.int64)
    Csuf = np.zeros((n_s, L, n_int))
    levels = [slice(int(int_start[j]), int(int_start[j]) + (1 << (a - j)) - 1) for j in range(a)]
    for s in range(n_s):
        k = int(nr[s])
        lk = lam[s, :k]
        for j, pts in enumerate(levels):
            blk = C[s, :, :, pts]
            Cabs[s, :, :, j] = np.abs(blk).max(axis=2)
            Csuf[s, :, pts] = np.cumsum(blk[:, 0, ::-1], axis=1)[:, ::-1]
        if k == 0 or a == 0 or np.abs(lk).min() < ZERO_MODE * np.abs(lk).max():
            # no equilibrium; a channel that reads neither state nor forcing (an open loop's top torque)
            # is its constant b_c at every point: bound 0
            eq_ok[s] = (a > 0) & (Cabs[s].max(axis=(0, 2)) == 0.0)
            continue
        xeq[s, 0, :k] = -beta_r[s, :k] / lk
        xeq[s, 1, :k] = -beta_d[s, :k] / lk if s == TAB_SLIP else 0.0
        for u in range(2):
            x = np.zeros(L)
            x[:N] = xeq[s, u].real
            x[N: 2 * N] = xeq[s, u].imag
            if u == 0:
                x[2 * N] = 1.0
            elif s == TAB_SLIP:
                x[2 * N + 1:] = 1.0
            v = np.einsum("lci,l->ci", C[s], x)
            for pts in levels:
                blk = v[:, pts]
                eq_marg[s, :, u] = np.maximum(eq_marg[s, :, u], np.abs(blk - blk[:, :1]).max(axis=1))
        eq_marg[s] *= MARGIN_SAFETY
        eq_ok[s] = 1
    return dict(xeq=xeq, Cabs=Cabs, eq_marg=eq_marg, eq_ok=eq_ok, Csuf=Csuf)


@njit(cache=True)
def block_bound(tb, s, c, j, i0, xi, r, g, slip):
    """``(v*, B)``: every interior point of channel ``c`` of this level-``j`` step lies in ``v* ± B``
    (before the channel's constant ``b_c``); ``i0`` its first interior point, ``xi`` the step's start state,
    ``r`` and ``g`` its forcing (``g`` read only when ``slip``).  O(N)."""
    N = xi.shape[0]
    nr = tb.nr[s]
    im_idx = tb.im_idx[s]
    C = tb.Cint[s]
    A = tb.Cabs[s]
    gbar = 0.0
    if slip:
        for q in range(NU):
            gbar += g[q]
        gbar /= NU
    v = C[2 * N, c, i0] * r
    bnd = 0.0
    size = A[2 * N, c, j] * abs(r)
    for k in range(nr):
        xs = tb.xeq[s, 0, k] * r + tb.xeq[s, 1, k] * gbar
        v += C[k, c, i0] * xs.real
        bnd += A[k, c, j] * abs(xi[k].real - xs.real)
        size += A[k, c, j] * abs(xi[k].real)
        if im_idx[k] >= 0:
            v += C[N + k, c, i0] * xs.imag
            bnd += A[N + k, c, j] * abs(xi[k].imag - xs.imag)
            size += A[N + k, c, j] * abs(xi[k].imag)
    if slip:
        for q in range(NU):
            v += C[2 * N + 1 + q, c, i0] * gbar
            bnd += A[2 * N + 1 + q, c, j] * abs(g[q] - gbar)
            size += A[2 * N + 1 + q, c, j] * abs(g[q])
    bnd += tb.eq_marg[s, c, 0] * abs(r) + tb.eq_marg[s, c, 1] * abs(gbar) + SUM_ROUNDING * size
    return v, bnd


@njit(cache=True)
def suffix_sum(tb, s, i, xi, r, g, slip):
    """``Σ_{i' ≥ i} v_{i'}`` of the bit-speed channel over the rest of the level's block from point ``i``."""
    N = xi.shape[0]
    nr = tb.nr[s]
    im_idx = tb.im_idx[s]
    S = tb.Csuf[s]
    acc = S[2 * N, i] * r
    for k in range(nr):
        acc += S[k, i] * xi[k].real
        if im_idx[k] >= 0:
            acc += S[N + k, i] * xi[k].imag
    if slip:
        for q in range(NU):
            acc += S[2 * N + 1 + q, i] * g[q]
    return acc


def without_bounds(model):
    """The same prepared model with every interior metric point computed (no channel bounds its blocks):
    the reference of the bounds' tests and of ``benchmarks/bench_metric_bounds.py``."""
    tb = Tables(*model.arrays["pack"])._replace(eq_ok=np.zeros_like(model.arrays["eq_ok"]))
    return dataclasses.replace(model, arrays={**model.arrays, "pack": tuple(tb)})
