"""Preparation of the modal engine: the closed loop from the top drive's contract, its modal form and
the step tables of every ladder level (:func:`prepare_fast`, cached).

Plant and linear top drive together form ``z = [x, x_k]`` (N states) with::

    ż = A_mode z + b_r r + b_d T_b(ω_b)

``A_mode`` is the closed loop with the plant's ``A`` (slip) or ``stick_matrix()``
(stick: bit row and column zeroed, ω_b ≡ 0).  The top drive enters only through
its :class:`~stickslip.control.contract.LoopForm` (``top.loop_form(plant)``).
Each mode matrix is diagonalised once, ``A = V Λ V⁻¹`` (conjugate pairs kept
once, states stored in a real form whose inverse gives ``V⁻¹``; on large loops
the slip mode of a full-order observer split by the separation principle); the
diagonalisation is refused when it is not accurate (reconstruction residual or
eigenvector condition number too large).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from stickslip.cache import make_cache
from stickslip.control.contract import LoopForm, unsupported
from stickslip.errors import StickslipInputError, fail
from stickslip.model.statespace import Plant
from stickslip.schedule import Schedule
from stickslip.sim.inputs import TopDrive
from stickslip.sim.modal.constants import (
    BIG_BYTES_MAX, BIT_TIME_SCALE, DEFAULT_H, FINEST_STEP, MAX_INTERIOR, MODAL_COND_MAX, MODAL_RESIDUAL_MAX, N_EVAL,
    NU, TAB_SLIP,
    TAB_STICK, Tables,
)
from stickslip.sim.modal.metric_bounds import skip_tables
from stickslip.sim.modal.tables import _build_tables

_MODEL_CACHE_SIZE = 16
#: Prepared models by the closed loop's matrices, and by the identity of (plant, top drive).
_MODELS = make_cache("fast.models", _MODEL_CACHE_SIZE)
_BY_IDENTITY = make_cache("fast.models_by_identity", _MODEL_CACHE_SIZE)


# --------------------------------------------------------------------------- modal form


@dataclass
class _Modal:
    lam: np.ndarray  # (nr,) complex, one per real eigenvalue / conjugate pair
    nr: int
    im_idx: np.ndarray  # (nr,) position of Im ξ_k in the real form, -1 for real modes
    W: np.ndarray  # (N, N): z = W η
    Winv: np.ndarray  # (N, N): η = Winv z
    Vr: np.ndarray  # (N, nr) eigenvectors (complex)
    Vinv_r: np.ndarray  # (nr, N) rows of V^-1
    weight: np.ndarray  # (nr,) 1 (real) or 2 (pair)
    cond: float
    residual: float

    def row(self, c: np.ndarray) -> np.ndarray:
        """Modal coefficients ĉ with ``c @ z = Re Σ ĉ_k ξ_k``."""
        out = self.weight * (np.asarray(c, dtype=float) @ self.Vr)
        out[self.im_idx < 0] = out[self.im_idx < 0].real
        return out

    def input(self, b: np.ndarray) -> np.ndarray:
        """Modal input vector β = V⁻¹ b (reps only)."""
        out = self.Vinv_r @ np.asarray(b, dtype=float)
        out[self.im_idx < 0] = out[self.im_idx < 0].real
        return out


#: Largest entry, relative to ``max |M|``, of the block that the separation principle makes zero (it is
#: the rounding of ``F + g_u c_z`` against ``B c_z``) [-].
SEPARATION_TOL = 1e-12


def _separated_eig(M: np.ndarray, m: int) -> tuple[np.ndarray, np.ndarray] | None:
    """Eigenvalues and unit right eigenvectors of a closed loop with a full-order observer, by the
    separation principle; None when ``M`` does not have that structure.

    With ``z = [x, x̂, w]`` (plant, its estimate, further controller states) and the estimation error
    ``e = x − x̂``, an observer of the plant's own model gives ``ė = (A − L C) e`` (the slip mode:
    the observer's model is the plant's), so in ``[x, w | e]`` the loop is block upper triangular::

        [[M₁₁, M₁₂], [0, M₂₂]],   M₁₁ = [[M_xx + M_xh, M_xw], [M_wx + M_wh, M_ww]],
        M₁₂ = −[M_xh; M_wh],      M₂₂ = M_hh − M_xh

    (J. O'Reilly, *Observers for Linear Systems*, Academic Press 1983, §2.4).  Two eigenproblems of
    half the size (an eighth of the flops each) replace one: ``M₁₁ = V₁ Λ₁ V₁⁻¹`` gives eigenvectors
    ``[v_x; v_x; v_w]``; an eigenpair ``(μ, v₂)`` of ``M₂₂`` gives ``[y_x; y_x − v₂; y_w]`` with
    ``y = (μ − M₁₁)⁻¹ M₁₂ v₂ = V₁ (μ − Λ₁)⁻¹ V₁⁻¹ M₁₂ v₂`` (all columns at once: one solve).
    """
    N = M.shape[0]
    if m < 1 or N < 2 * m:
        return None
    x, h, w = slice(0, m), slice(m, 2 * m), slice(2 * m, N)
    zero = np.hstack([M[x, x] - M[h, x] + M[x, h] - M[h, h], M[x, w] - M[h, w]])
    if np.abs(zero).max() > SEPARATION_TOL * np.abs(M).max():
        return None
    M11 = np.block([[M[x, x] + M[x, h], M[x, w]], [M[w, x] + M[w, h], M[w, w]]])
    M12 = -np.vstack([M[x, h], M[w, h]])
    l1, V1 = np.linalg.eig(M11)
    l2, V2 = np.linalg.eig(M[h, h] - M[x, h])
    gap = l2[None, :] - l1[:, None]
    if not np.all(np.abs(gap) > 0):
        return None  # a repeated eigenvalue across the blocks: leave it to the full decomposition
    try:
        Y = V1 @ (np.linalg.solve(V1, M12 @ V2) / gap)
    except np.linalg.LinAlgError:
        return None
    k1 = N - m
    V = np.empty((N, N), complex)
    V[x, :k1], V[h, :k1], V[w, :k1] = V1[:m], V1[:m], V1[m:]
    V[x, k1:], V[h, k1:], V[w, k1:] = Y[:m], Y[:m] - V2, Y[m:]
    V /= np.linalg.norm(V, axis=0)  # unit columns, as dgeev returns them
    return np.concatenate([l1, l2]), V


def _defective(what: str) -> StickslipInputError:
    return StickslipInputError(
        f"engine: the {what} closed-loop matrix is defective (repeated eigenvalues without a full set of "
        "eigenvectors); the fast engine cannot use it, use engine='reference'"
    )


def _check_accuracy(what: str, cond: float, residual: float) -> None:
    """Refuse a decomposition whose reconstruction residual or eigenvector condition number is too large."""
    if not np.isfinite(residual) or residual > MODAL_RESIDUAL_MAX or cond > MODAL_COND_MAX:
        raise StickslipInputError(
            f"engine: the fast engine cannot diagonalise the {what} closed loop accurately (eigenvector condition "
            f"number {cond:.3g}, reconstruction residual {residual:.3g}; nearly repeated poles?); use "
            "engine='reference'"
        )


def _real_form(w: np.ndarray, V: np.ndarray, what: str) -> tuple:
    """The engine's real form of ``M = V Λ V⁻¹``: one representative per conjugate pair.

    Returns ``(reps, cpx, im_idx, weight, lam, Vr, W)``: the representatives' indices, which of them are
    complex, the row of each pair's imaginary part, the weights (2 for a pair), their eigenvalues (real
    modes exactly real), their eigenvector columns and ``W`` (real parts and −2·imaginary parts of the
    pairs' eigenvectors, so that ``z = W ξ`` in real modal coordinates).
    """
    N = V.shape[0]
    if np.count_nonzero(w.imag > 0) != np.count_nonzero(w.imag < 0):
        raise StickslipInputError(f"engine: eigenvalues of the {what} closed loop are not in conjugate pairs")
    reps = np.flatnonzero(w.imag >= 0)
    nr = reps.size
    cpx = w[reps].imag > 0
    im_idx = np.full(nr, -1, dtype=np.int64)
    im_idx[cpx] = nr + np.arange(np.count_nonzero(cpx))
    weight = np.where(cpx, 2.0, 1.0)
    Vr = V[:, reps].copy()
    Vr[:, ~cpx] = Vr[:, ~cpx].real
    W = np.zeros((N, N))
    W[:, :nr] = weight * Vr.real
    W[:, im_idx[cpx]] = -2.0 * Vr[:, cpx].imag
    lam = w[reps].astype(complex)
    lam[~cpx] = lam[~cpx].real
    return reps, cpx, im_idx, weight, lam, Vr, W


def _residual(M: np.ndarray, apply_decomposition) -> float:
    """Relative reconstruction residual of ``M = V Λ V⁻¹`` on three random vectors (O(N²), not a full product)."""
    X = np.random.default_rng(12345).standard_normal((M.shape[0], 3))
    MX = M @ X
    return float(np.linalg.norm(apply_decomposition(X) - MX) / max(np.linalg.norm(MX), 1e-300))


def _modal_complex(M: np.ndarray, what: str) -> _Modal:
    """:func:`_modal` of a small loop: ``V⁻¹`` by the complex inverse of ``V`` (one ``dgeev`` per mode).

    Below :data:`THREADED_MIN_STATES` states the preparation costs milliseconds either way; this
    route keeps small models' arrays as they were (some runs that fail, e.g. a diverging one, are
    classified by which of two bounds round-off trips first).
    """
    N = M.shape[0]
    w, V = np.linalg.eig(M)
    try:
        Vinv = np.linalg.inv(V)
    except np.linalg.LinAlgError:
        raise _defective(what) from None
    residual = _residual(M, lambda X: V @ (w[:, None] * (Vinv @ X)))
    cond = float(np.linalg.norm(V, 1) * np.linalg.norm(Vinv, 1))
    _check_accuracy(what, cond, residual)
    reps, cpx, im_idx, weight, lam, Vr, W = _real_form(w, V, what)
    nr = reps.size
    Vinv_r = Vinv[reps, :].copy()
    Vinv_r[~cpx] = Vinv_r[~cpx].real
    Winv = np.zeros((N, N))
    Winv[:nr] = Vinv_r.real
    Winv[im_idx[cpx]] = Vinv_r[cpx].imag
    return _Modal(lam, nr, im_idx, np.ascontiguousarray(W), np.ascontiguousarray(Winv), Vr, Vinv_r, weight,
                  cond, residual)


def _modal(M: np.ndarray, what: str, observed: int = 0) -> _Modal:
    """Eigendecomposition ``M = V Λ V⁻¹`` of one mode matrix in the engine's real form.

    One ``dgeev`` (:func:`numpy.linalg.eig`, eigenvalues and right eigenvectors), or two of half the
    size when the first ``observed`` controller states estimate the plant and the separation
    principle splits the loop (:func:`_separated_eig`); ``V⁻¹`` is not
    formed in complex arithmetic: the real form ``W`` (real parts and −2·imaginary parts of the
    pairs' eigenvectors) is inverted in real arithmetic (a quarter of the flops of the complex
    inverse) and the rows of ``V⁻¹`` are read off ``W⁻¹`` (``ξ_k = (W⁻¹ z)_k + i (W⁻¹ z)_{im(k)}``).
    """
    split = _separated_eig(M, observed) if observed else None
    w, V = split if split is not None else np.linalg.eig(M)
    reps, cpx, im_idx, weight, lam, Vr, W = _real_form(w, V, what)
    nr = reps.size
    try:
        Winv = np.linalg.inv(W)
    except np.linalg.LinAlgError:
        raise _defective(what) from None
    Vinv_r = Winv[:nr].astype(complex)
    Vinv_r[cpx] += 1j * Winv[im_idx[cpx]]
    residual = _residual(M, lambda X: ((Vr * weight) @ (lam[:, None] * (Vinv_r @ X))).real)
    # ‖V‖₁ ‖V⁻¹‖₁ of the full complex V (a pair's conjugate columns and rows have equal moduli)
    cond = float(np.abs(Vr).sum(axis=0).max() * (weight[:, None] * np.abs(Vinv_r)).sum(axis=0).max())
    _check_accuracy(what, cond, residual)
    return _Modal(lam, nr, im_idx, np.ascontiguousarray(W), np.ascontiguousarray(Winv), Vr, Vinv_r, weight,
                  cond, residual)


# --------------------------------------------------------------------------- the closed loop


def _loop_of(plant: Plant, top: TopDrive) -> LoopForm:
    """The top drive's closed-loop contract: ``top.loop_form(plant)`` (see :mod:`stickslip.control.contract`)."""
    own = getattr(top, "loop_form", None)
    if own is None:
        raise unsupported(top, "it has no loop_form(plant)")
    return own(plant)


def _refusal(form: LoopForm) -> str | None:
    """Why the modal method cannot take ``form`` (None when it can)."""
    if form.sat_gain != 0.0:
        return (f"the fast engine does not support controller '{form.kind}'; use engine='reference' (its sat() "
                "boundary layer is a second nonlinearity, which the modal method cannot propagate exactly)")
    if form.wrapped:
        return ("the fast engine does not support a realistic top drive (sampling, noise, delay, limits or "
                "motor lag); use engine='reference'")
    if not isinstance(form.schedule, Schedule):
        return f"the fast engine needs the drive schedule of the top drive, got {type(form.schedule).__name__!r}"
    return None


def _shaped(form: LoopForm, name: str, shape: tuple) -> np.ndarray:
    """The float array ``form.<name>``, checked to have ``shape``."""
    v = np.asarray(getattr(form, name), dtype=float)
    if v.shape != shape:
        raise StickslipInputError(f"engine: loop form of kind {form.kind!r}: {name} has shape {v.shape}, "
                                  f"expected {shape} (m plant states, n_inner = {form.n_inner})")
    return v


def _closed_loop(plant: Plant, form: LoopForm) -> dict:
    """The closed loop ``ż = A_mode z + b_r r + b_d T_b`` over ``z = [x, x_k]`` from a :class:`LoopForm`.

    With ``u = c_x x + c_z z + c_r r`` (no sat term) and ``ż_k = F z_k + g_u u + G_x x + g_r r``::

        A[:m, :m] = A_p + B c_x      A[:m, m:] = B c_z        b_r[:m] = B c_r
        A[m:, :m] = G_x + g_u c_x    A[m:, m:] = F + g_u c_z  b_r[m:] = g_r + g_u c_r

    ``A_p`` is the plant's slip matrix or its stick matrix; the top torque is ``u_row · z + u_r r``.
    """
    why = _refusal(form)
    if why is not None:
        raise StickslipInputError(f"engine: {why}")
    m, k = plant.m, int(form.n_inner)
    cx, cz, F, g_u, G_x, g_r = (_shaped(form, name, shape) for name, shape in
                                (("cx", (m,)), ("cz", (k,)), ("F", (k, k)), ("g_u", (k,)), ("G_x", (k, m)),
                                 ("g_r", (k,))))
    cr = float(form.cr)
    B = np.asarray(plant.B, float)
    N = m + k
    mats = []
    for Ap in (plant.stick_matrix(), plant.A):
        M = np.zeros((N, N))
        M[:m, :m] = np.asarray(Ap, float) + np.outer(B, cx)
        M[:m, m:] = np.outer(B, cz)
        M[m:, :m] = G_x + np.outer(g_u, cx)
        M[m:, m:] = F + np.outer(g_u, cz)
        mats.append(M)
    b_r = np.concatenate([B * cr, g_r + g_u * cr])
    b_d = np.concatenate([np.asarray(plant.B1, float), np.zeros(k)])
    u_row = np.concatenate([cx, cz])
    return {"kind": form.kind, "N": N, "k": k, "A": tuple(mats), "b_r": b_r, "b_d": b_d, "u_row": u_row,
            "u_r": cr, "schedule": form.schedule}


# --------------------------------------------------------------------------- the prepared model


@dataclass
class FastModel:
    """Precomputed closed loop of one plant + top drive for the fast engine.

    Depends on the plant, the controller (or the open-loop torque input), the
    output step and the largest step; not on the bit–rock law, the weight on
    bit, the reference values or the initial state (those are per run).

    Attributes
    ----------
    N : int
        Closed-loop states ``[x, x_k]``.
    kind : str
        ``"torque"`` (open loop: the input r is the top torque) or ``"linear"``
        (a controller: r is its speed reference).
    dt_out, h, finest : float
        Output step, largest and smallest step of the ladder [s].
    a, J : int
        ``h = dt_out · 2^a``; ``J`` levels below ``h``.
    arrays : dict
        Kernel arrays (modal data and step tables); ``arrays["tables"]`` is the kernels' :class:`Tables`.
    modal_info : dict
        Eigenvector condition numbers and reconstruction residuals (stick, slip).
    """

    plant: Plant
    kind: str
    N: int
    m: int
    k: int
    dt_out: float
    h: float
    finest: float
    a: int
    J: int
    u_row: np.ndarray
    u_r: float
    schedule: Schedule
    arrays: dict = field(repr=False)
    modal_info: dict = field(default_factory=dict)

    def big(self) -> np.ndarray | None:
        """Interior-point tables ``(2, a, N + 1 + NU, (2^a − 1)·N)`` (built on first use; None if too large).

        Only single runs with full output need them (batches evaluate their metrics in the kernel).
        """
        A = self.arrays
        if "big" not in A:
            big = None
            if A["big_fits"]:
                N, a = self.N, self.a
                levels = _interior_matrices(A["nr"], A["im_idx"], A["W"], A["Eint"], A["Print"], A["Pdint"],
                                            A["int_start"], a, N)
                big = np.zeros((2, a, N + 1 + NU, ((1 << a) - 1) * N))
                for s_ in range(2):
                    for j in range(a):
                        big[s_, j, :, : levels[s_][j].shape[1]] = levels[s_][j]
            A["big"] = big
        return A["big"]

    @property
    def tables(self) -> Tables:
        """The kernels' pack of this closed loop (:class:`~stickslip.sim.modal.constants.Tables`)."""
        return self.arrays["tables"]


def finest_step(plant: Plant) -> float:
    """Finest ladder step for ``plant`` [s]: :data:`FINEST_STEP`, shorter on strings faster than the paper's.

    The bit's local time scale ``sqrt(J_b / k_b)`` (bit inertia on the last link) sets how fast the bit
    speed and the friction torque can change; on a laboratory rig it is 20-30x shorter than on the
    paper's string, and a fixed 1e-4 s finest step cannot reach the defect tolerance there.
    """
    J_b = float(plant.string.J[-1])
    k_b = float(plant.string.k[-1]) if len(plant.string.k) else 0.0
    if not (J_b > 0 and k_b > 0):
        return FINEST_STEP
    return FINEST_STEP * min(1.0, math.sqrt(J_b / k_b) / BIT_TIME_SCALE)


def _ladder(dt_out: float, h: float | None, finest: float = FINEST_STEP) -> tuple[float, int, int]:
    h = DEFAULT_H if h is None else float(h)
    if not (math.isfinite(h) and h > 0):
        raise fail("h", "must be a finite number > 0 [s]", h)
    a = int(math.floor(math.log2(h / dt_out) + 1e-9))
    a = min(a, int(math.log2(MAX_INTERIOR)))
    H0 = dt_out * 2.0**a
    J = max(a, int(math.ceil(math.log2(H0 / finest) - 1e-9)), 0)
    return H0, J, a



def _interior_matrices(nr_arr, im_idx, W, Eint, Print, Pdint, int_start, a, N):
    """Per mode and level j < a: (N + 1 + NU, cnt·N) maps [η0, r, g] -> physical states at the interior points."""
    big = [[None] * max(a, 0) for _ in range(2)]
    K = N + 1 + NU
    for s in range(2):
        nr = int(nr_arr[s])
        imi = im_idx[s, :nr]
        cpx = imi >= 0
        ks = np.arange(nr)
        kc, ic = ks[cpx], imi[cpx]
        for j in range(a):
            cnt = (1 << (a - j)) - 1
            sl = slice(int_start[j], int_start[j] + cnt)
            E = Eint[s, sl, :nr]
            M = np.zeros((cnt, N, K))
            M[:, ks, ks] = E.real
            M[:, kc, ic] = -E[:, cpx].imag
            M[:, ic, kc] = E[:, cpx].imag
            M[:, ic, ic] = E[:, cpx].real
            # real form of the r and g responses: Re at k, Im at im_idx[k]
            resp = np.concatenate([Print[s, sl, None, :nr], Pdint[s, sl, :, :nr]], axis=1)  # (cnt, 1 + NU, nr)
            M[:, ks, N:] = resp.real.transpose(0, 2, 1)
            M[:, ic, N:] = resp[:, :, cpx].imag.transpose(0, 2, 1)
            blocks = W[s][None] @ M  # (cnt, N, K)
            big[s][j] = np.ascontiguousarray(blocks.reshape(cnt * N, K).T)
    return big




def _metric_channels(chat_w, chat_u, Eint, Print, Pdint) -> np.ndarray:
    """Interior-point tables of the two metric channels (bit speed, top torque without ``u_r r``).

    ``C[s, i, c, :N]`` multiplies the modal start state (complex, real part taken), ``C[s, i, c, N]``
    the input r and ``C[s, i, c, N + 1 + q]`` the friction node value g_q — the same sums as
    propagating all N modes to interior point i and applying the channel row, for O(N) per point.
    """
    n_s, n_int, N = Eint.shape
    C = np.zeros((n_s, n_int, 2, N + 1 + NU), complex)
    for c, chat in enumerate((chat_w, chat_u)):
        C[:, :, c, :N] = chat[:, None, :] * Eint
        C[:, :, c, N] = np.einsum("sk,sik->si", chat, Print).real
        C[:, :, c, N + 1 :] = np.einsum("sk,siqk->siq", chat, Pdint).real
    return C

def _metric_table(C: np.ndarray) -> np.ndarray:
    """:func:`_metric_channels` in real arithmetic, point index last: ``T[s, k, c, i]`` multiplies
    ``Re ξ_k`` (k < N), ``Im ξ_k`` (N <= k < 2N: the coefficient is ``−Im C``, as ``Re(C ξ) = Re C Re ξ −
    Im C Im ξ``), r (k = 2N) and g_q (k = 2N + 1 + q) for channel c at interior point i; the kernel sums
    over k with the point index innermost (contiguous, vectorised)."""
    n_s, n_int, n_c, K = C.shape
    N = K - 1 - NU
    T = np.zeros((n_s, 2 * N + 1 + NU, n_c, n_int))
    T[:, :N] = C[..., :N].real.transpose(0, 3, 2, 1)
    T[:, N : 2 * N] = -C[..., :N].imag.transpose(0, 3, 2, 1)
    T[:, 2 * N :] = C[..., N:].real.transpose(0, 3, 2, 1)
    return np.ascontiguousarray(T)


# --------------------------------------------------------------------------- preparation and caches


def prepare_fast(plant: Plant, top: TopDrive, dt_out: float = 0.01, h: float | None = None) -> FastModel:
    """Diagonalise the closed loop and build the step tables (cached on the matrices).

    Parameters
    ----------
    plant : Plant
    top : TopDrive
        Any top drive whose closed-loop contract ``top.loop_form(plant)``
        (:class:`~stickslip.control.contract.LoopForm`) is linear: no ``sat``
        term (``sat_gain == 0``) and not ``wrapped`` in a realistic actuator.
        The loop may measure any plant state (full-state rows ``c_x``, ``G_x``).
    dt_out : float
        Output step [s].
    h : float, optional
        Largest step [s] (default :data:`DEFAULT_H`); rounded down to
        ``dt_out · 2^a`` (at most 128 output intervals per step).

    Raises
    ------
    StickslipInputError
        Unsupported top drive (e.g. sliding-mode control) or a closed loop the
        engine cannot diagonalise accurately.
    """
    if not (math.isfinite(dt_out) and dt_out > 0):
        raise fail("dt_out", "must be a finite number > 0 [s]", dt_out)
    model = _known_model(plant, top, dt_out, h)
    if model is None:
        model = _remember(plant, top, dt_out, h, _prepare(plant, _loop_of(plant, top), dt_out, h))
    return model


def _known_model(plant: Plant, top: TopDrive, dt_out: float, h: float | None) -> FastModel | None:
    """The model of a recent call with the same plant and top-drive objects (both treated as immutable)."""
    seen = _BY_IDENTITY.get((id(plant), id(top), dt_out, h))
    if seen is not None and seen[0] is plant and seen[1] is top:
        return seen[2]
    return None


def _remember(plant: Plant, top: TopDrive, dt_out: float, h: float | None, model: FastModel) -> FastModel:
    """Store ``model`` for :func:`_known_model` (the entry holds the objects: their ids are not reused)."""
    return _BY_IDENTITY.put((id(plant), id(top), dt_out, h), (plant, top, model))[2]


def _prepare(plant: Plant, form: LoopForm, dt_out: float, h: float | None) -> FastModel:
    """The model of the closed loop of ``plant`` and ``form`` (shared with any equal closed loop)."""
    cl = _closed_loop(plant, form)
    H0, J, a = _ladder(dt_out, h, finest_step(plant))
    key = (cl["kind"], cl["A"][0].tobytes(), cl["A"][1].tobytes(), cl["b_r"].tobytes(), cl["b_d"].tobytes(),
           cl["u_row"].tobytes(), cl["u_r"], np.asarray(plant.T1_row).tobytes(), plant.bit, dt_out, H0, J)
    hit = _MODELS.get(key)
    if hit is None:
        hit = _MODELS.put(key, _build_model(plant, cl, dt_out, H0, J, a))
    if hit.plant is not plant or hit.schedule is not cl["schedule"]:
        hit = FastModel(plant, hit.kind, hit.N, hit.m, hit.k, hit.dt_out, hit.h, hit.finest, hit.a, hit.J,
                        hit.u_row, hit.u_r, cl["schedule"], hit.arrays, hit.modal_info)
    return hit


#: From this many closed-loop states on, the slip loop of a full-order observer is split by the separation
#: principle (:func:`_separated_eig`; n = 256 elements: 1.4 s instead of 3.6 s for that mode; below, its
#: extra products cost more than they save) and the diagonalisation runs with the BLAS threads of
#: :func:`stickslip.control.riccati.design_threads` (the idle cores): a second OpenBLAS thread on a
#: busy core makes ``dgeev`` several times slower (n = 128 elements, 511 states, under load:
#: 9.5 s with 2 threads vs 1.3 s with 1; ``benchmarks/bench_size.py``).
THREADED_MIN_STATES = 256


def _diagonalised(mats: tuple, m: int = 0) -> tuple[_Modal, _Modal]:
    """The stick and slip matrices diagonalised: :func:`_modal_complex` below :data:`THREADED_MIN_STATES`
    states; from there on :func:`_modal` (real-form inverse, the separation principle with ``m`` plant
    states) with deliberately chosen BLAS threads."""
    if mats[0].shape[0] < THREADED_MIN_STATES:  # small loops: one dgeev each, no thread limits (µs matter)
        return _modal_complex(mats[0], "stick"), _modal_complex(mats[1], "slip")
    from stickslip.control.riccati import blas_threads

    with blas_threads():
        return _modal(mats[0], "stick", m), _modal(mats[1], "slip", m)


def _modal_arrays(plant: Plant, cl: dict) -> tuple[dict, tuple]:
    """Modal data of both modes: eigenvalues, real forms, modal inputs and output rows; and the two modes."""
    N = cl["N"]
    t1row = np.concatenate([np.asarray(plant.T1_row, float), np.zeros(N - plant.m)])
    e_bit = np.zeros(N)
    e_bit[plant.bit] = 1.0
    mods = _diagonalised(cl["A"], plant.m)
    lam = np.zeros((2, N), complex)
    nr = np.zeros(2, np.int64)
    im_idx = np.full((2, N), -1, np.int64)
    W = np.zeros((2, N, N))
    Winv = np.zeros((2, N, N))
    beta_r = np.zeros((2, N), complex)
    beta_d = np.zeros((2, N), complex)
    chat_w = np.zeros((2, N), complex)
    chat_T = np.zeros((2, N), complex)
    chat_u = np.zeros((2, N), complex)
    for s, md in enumerate(mods):
        nr[s] = md.nr
        lam[s, : md.nr] = md.lam
        im_idx[s, : md.nr] = md.im_idx
        W[s] = md.W
        Winv[s] = md.Winv
        beta_r[s, : md.nr] = md.input(cl["b_r"])
        beta_d[s, : md.nr] = md.input(cl["b_d"]) if s == TAB_SLIP else 0.0
        chat_w[s, : md.nr] = md.row(e_bit)
        chat_T[s, : md.nr] = md.row(t1row)
        chat_u[s, : md.nr] = md.row(cl["u_row"])
    cby = np.array([[t1row @ cl["b_r"], 0.0], [e_bit @ cl["b_r"], e_bit @ cl["b_d"]]])
    arrays = dict(lam=lam, nr=nr, im_idx=im_idx, W=W, WT=np.ascontiguousarray(W.transpose(0, 2, 1)), Winv=Winv,
                  beta_r=beta_r, beta_d=beta_d, chat_w=chat_w, chat_T=chat_T, chat_u=chat_u, t1row=t1row, cby=cby)
    return arrays, mods


def _step_tables(A: dict, H0: float, J: int, a: int) -> None:
    """The step tables of every level and the interior tables, into the model arrays ``A``."""
    N = A["lam"].shape[1]
    P = N_EVAL
    int_start = np.zeros(J + 1, np.int64)
    n_int = 0
    for j in range(J + 1):
        int_start[j] = n_int
        if j < a:
            n_int += (1 << (a - j)) - 1
    n_int = max(n_int, 1)
    T = dict(Rt=np.zeros((2, J + 1, P, 2, N), complex), rhot=np.zeros((2, J + 1, P, 2)),
             Wgt=np.zeros((2, J + 1, P, 2, NU)), Eend=np.zeros((2, J + 1, N), complex),
             Prend=np.zeros((2, J + 1, N), complex), Pdend=np.zeros((2, J + 1, NU, N), complex),
             int_start=int_start, Eint=np.zeros((2, n_int, N), complex), Print=np.zeros((2, n_int, N), complex),
             Pdint=np.zeros((2, n_int, NU, N), complex))
    chat_y = np.ascontiguousarray(np.stack([A["chat_T"][TAB_STICK], A["chat_w"][TAB_SLIP]]))
    _build_tables((A["lam"], A["beta_r"], A["beta_d"], chat_y, A["cby"], A["nr"]), H0, J, a, tuple(T.values()))
    A.update(T)
    A["Cint"] = _metric_table(_metric_channels(A["chat_w"], A["chat_u"], T["Eint"], T["Print"], T["Pdint"]))
    A.update(skip_tables(A["lam"], A["nr"], A["beta_r"], A["beta_d"], A["Cint"], int_start, a))


def _build_model(plant: Plant, cl: dict, dt_out: float, H0: float, J: int, a: int) -> FastModel:
    """Diagonalise both modes and build every table of a new model."""
    N = cl["N"]
    A, mods = _modal_arrays(plant, cl)
    _step_tables(A, H0, J, a)
    A["big_fits"] = a > 0 and 2 * a * ((1 << a) - 1) * N * (N + 1 + NU) * 8 <= BIG_BYTES_MAX
    A["tables"] = Tables(*(A[name] for name in Tables._fields[:-5]), float(cl["u_r"]), int(plant.bit), float(H0),
                         int(J), int(a))
    A["pack"] = tuple(A["tables"])  # what the kernels are called with (see kernel._run_single)
    info = {
        "eigvec_cond": [mods[0].cond, mods[1].cond],
        "modal_residual": [mods[0].residual, mods[1].residual],
        "max_abs_eigenvalue_1_s": float(max(np.abs(mods[0].lam).max(), np.abs(mods[1].lam).max())),
    }
    return FastModel(plant, cl["kind"], N, plant.m, cl["k"], dt_out, H0, H0 / 2.0**J, a, J, cl["u_row"], cl["u_r"],
                     cl["schedule"], A, info)
