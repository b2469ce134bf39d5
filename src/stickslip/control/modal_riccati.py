"""Single-input algebraic Riccati equations of long strings, solved in the plant's modal coordinates.

Every Riccati equation of the package has one input column: the LQR gain (11)
of the augmented plant (one top torque) and the Kalman gain of the plant (one
measured top speed, the dual).  For such an equation

    Aᵀ X + X A − X b bᵀ X / r + Q = 0

the eigen-decomposition ``A = V Λ V⁻¹`` (one ``dgeev`` of the plant, shared by
both designs) turns Newton's method (Kleinman 1968) into an O(k²) problem per
step plus one dense k × k solve, instead of the O(k³) Hamiltonian sign
iteration (:mod:`stickslip.control.riccati`, ten 2k × 2k inversions).  With
``X̃ = Vᴴ X V``, ``b̃ = V⁻¹ b``, ``Q̃ = Vᴴ Q V`` and the gain iterate
``K_j = κ_j V⁻¹`` the Kleinman Lyapunov equation
``(A − b K_j)ᵀ X + X (A − b K_j) + Q + r K_jᵀ K_j = 0`` becomes

    Λ̄ X̃ + X̃ Λ = −M + κ̃ᴴ pᴴ + p κ̃,   M = Q̃ + r κᴴ κ,   p = X̃ b̃,

(``κ̃`` the iterate's part beyond the stabilising start), so
``X̃_ij = −(M_ij − κ̃*_i p*_j − p_i κ̃_j) / (λ̄_i + λ_j)`` (a Cauchy-like
matrix) and ``p`` alone solves the k × k linear system

    p_i (1 − s_i) − κ̃*_i Σ_j b̃_j p*_j / (λ̄_i + λ_j) = −Σ_j (M_ij b̃_j) / (λ̄_i + λ_j),
    s_i = Σ_j κ̃_j b̃_j / (λ̄_i + λ_j),

which is complex-linear because ``p*`` is ``p`` with conjugate modes swapped.
The next gain is ``κ_{j+1} = pᴴ / r`` (``K = bᵀ X / r``).  Kleinman's iteration
converges monotonically and quadratically from any stabilising gain (12 steps
from the paper's string up to 1 024 elements).

Modes on or near the imaginary axis (the internal model's integrator, the
constant bit-torque state of the augmented observer) are first moved by a
small Riccati design on those modes alone; ``A − b k₀`` then keeps every other
eigenvector, and its new ones follow in closed form (``w_i = b̃_i (κ₀·y) /
(λ_i − μ)``), so the start is stabilising without a second ``dgeev``.

Every solution is checked on the physical equation: the relative residual
``‖Res(X) Z‖_F / (‖Q Z‖_F + 2 ‖Aᵀ X Z‖_F + ‖X G X Z‖_F)`` on
:data:`PROBES` random probe vectors ``Z`` (``E ‖Res z‖² = ‖Res‖_F²``; O(k²)
each, ``X`` applied through its modal factors) must stay below
:data:`~stickslip.control.riccati.RESIDUAL_MAX`; otherwise
:class:`~stickslip.control.riccati.RiccatiFailure` sends the caller to the
sign or dense route.  Stability of ``A − b K`` is proven by Lyapunov's theorem
from the Cholesky factor of ``X̃`` (positive definite ⇔ ``X`` is).

References: D. L. Kleinman, "On an iterative technique for Riccati equation
computations", IEEE Trans. Autom. Control 13 (1968) 114–115; P. Lancaster &
L. Rodman, *Algebraic Riccati Equations* (Oxford 1995), ch. 9; the
closed-form eigenvectors of a diagonal-plus-rank-one matrix: G. H. Golub, "Some
modified matrix eigenvalue problems", SIAM Rev. 15 (1973) 318–334.
"""

from __future__ import annotations

import hashlib
import warnings
from dataclasses import dataclass

import numpy as np

from stickslip.control.riccati import RESIDUAL_MAX, RiccatiFailure, blas_threads

#: Random probe vectors of the residual check [-].
PROBES = 8
#: Kleinman steps stop when the gain changes by less than this, relative [-] …
GAIN_TOL = 1e-13
#: … or when a change below :data:`STALL_FROM` no longer halves (round-off floor) [-].
STALL_FROM = 1e-9
#: At most this many Kleinman steps [-].
MAX_STEPS = 60
#: A mode with ``Re λ > −MARGINAL · max|λ|`` is moved by the stabilising start [-].
MARGINAL = 1e-9


@dataclass(frozen=True)
class Modes:
    """Eigen-decomposition ``A = V diag(lam) V⁻¹`` of a real matrix.

    Attributes
    ----------
    lam : ndarray, shape (k,)
        Eigenvalues [1/s]; complex ones in conjugate pairs.
    V, Vinv : ndarray, shape (k, k)
        Right eigenvectors (columns) and their inverse; conjugate eigenvalues
        have conjugate columns / rows.
    pair : ndarray of int, shape (k,)
        ``lam[pair[i]] == conj(lam[i])``.
    """

    lam: np.ndarray
    V: np.ndarray
    Vinv: np.ndarray
    pair: np.ndarray

    def transposed(self) -> "Modes":
        """The modes of ``Aᵀ``: same eigenvalues, ``V⁻ᵀ`` and ``Vᵀ``."""
        return Modes(self.lam, self.Vinv.T, self.V.T, self.pair)


def _pairing(lam: np.ndarray) -> np.ndarray:
    """``pair[i]``: index of the conjugate of ``lam[i]`` (LAPACK returns conjugates adjacent, ``+`` first)."""
    k = lam.size
    pair = np.arange(k)
    i = 0
    while i < k:
        if lam[i].imag != 0.0:
            if i + 1 >= k or lam[i + 1] != np.conj(lam[i]):
                raise RiccatiFailure("eigenvalues not in adjacent conjugate pairs")
            pair[i], pair[i + 1] = i + 1, i
            i += 2
        else:
            i += 1
    return pair


_CACHE: dict[str, Modes] = {}
#: Decompositions kept (the plant's, shared by the LQR and the Kalman design) [-].
CACHE_SIZE = 2


def modes_of(A: np.ndarray) -> Modes:
    """:class:`Modes` of the real square matrix ``A`` (``dgeev`` with balancing, then ``V⁻¹``), cached by content.

    The BLAS threads are those of :func:`~stickslip.control.riccati.design_threads` (idle cores).

    Raises
    ------
    RiccatiFailure
        A singular ``V`` (a defective matrix; nearly defective ones are caught by the residual check).
    """
    from scipy.linalg import eig, inv

    A = np.ascontiguousarray(A, dtype=float)
    key = hashlib.blake2b(A.tobytes(), digest_size=16).hexdigest() + str(A.shape)
    if key in _CACHE:
        return _CACHE[key]
    with blas_threads():
        lam, V = eig(A, check_finite=False)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)  # scipy's note on a singular (defective) V
                Vinv = inv(V, check_finite=False)
        except np.linalg.LinAlgError:
            raise RiccatiFailure("singular eigenvector matrix") from None
    modes = Modes(lam, V, Vinv, _pairing(lam))
    while len(_CACHE) >= CACHE_SIZE:
        _CACHE.pop(next(iter(_CACHE)))
    _CACHE[key] = modes
    return modes


def block_lower_modes(top: Modes, A21: np.ndarray, A22: np.ndarray) -> Modes:
    """Modes of ``[[A11, 0], [A21, A22]]`` from those of ``A11`` (``top``) and a small ``A22`` (q × q).

    Plant mode ``(λ, v)`` → ``[v; (λ I − A22)⁻¹ A21 v]``; mode ``(μ, w)`` of ``A22`` → ``[0; w]`` —
    the augmented plant (7) from the plant's decomposition in O(k² q).
    """
    from scipy.linalg import eig

    k, q = top.lam.size, A22.shape[0]
    mu, W = eig(A22)
    shifted = top.lam[:, None, None] * np.eye(q) - A22  # (k, q, q): λ_i I − A22 for every plant mode
    Y = np.linalg.solve(shifted, (A21 @ top.V).T[:, :, None])[:, :, 0].T
    lam = np.concatenate([top.lam, mu])
    V = np.block([[top.V, np.zeros((k, q))], [Y, W]])
    Winv = np.linalg.inv(W)
    Vinv = np.block([[top.Vinv, np.zeros((k, q))], [-Winv @ (Y @ top.Vinv), Winv]])
    pair = np.concatenate([top.pair, k + _pairing(mu)])
    return Modes(lam, V, Vinv, pair)


def _symmetrise(lam, V, Vinv, idx, pair):
    """Conjugate columns/rows for the conjugate modes among ``idx`` (real ones made real)."""
    for i in idx:
        j = pair[i]
        if j == i:
            c = V[:, i]
            ph = c[np.argmax(np.abs(c))]
            ph = ph / abs(ph)
            V[:, i] = (c / ph).real
            Vinv[i, :] = (Vinv[i, :] * ph).real
            lam[i] = lam[i].real
        elif i < j:
            V[:, j] = np.conj(V[:, i])
            Vinv[j, :] = np.conj(Vinv[i, :])
            lam[j] = np.conj(lam[i])


def _marginal_pairing(mu: np.ndarray, Z: np.ndarray) -> np.ndarray:
    """Conjugate partners among the moved modes ``mu`` (indices into ``Z``)."""
    part = np.full(mu.size, -1)
    for a in range(mu.size):
        if part[a] >= 0:
            continue
        if abs(mu[a].imag) <= 1e-12 * max(1.0, abs(mu[a])):
            part[a] = a
            continue
        d = np.abs(mu - np.conj(mu[a]))
        d[a] = np.inf
        d[part >= 0] = np.inf
        b = int(np.argmin(d))
        part[a], part[b] = b, a
    return Z[part]


def stabilising_start(modes: Modes, b: np.ndarray, r: float) -> tuple[Modes, np.ndarray]:
    """A gain ``k₀`` that moves the marginal modes only, and the modes of ``A − b k₀``.

    Returns ``(modes of A − b k₀, k₀)``; ``k₀ = 0`` and the same modes when ``A`` is stable.

    Raises
    ------
    RiccatiFailure
        A marginal mode ``b`` does not reach, or a non-stabilising start.
    """
    from scipy.linalg import solve_continuous_are

    lam, V, Vinv = modes.lam, modes.V, modes.Vinv
    k = lam.size
    scale = float(np.max(np.abs(lam)))
    Z = np.flatnonzero(lam.real > -MARGINAL * scale)
    if Z.size == 0:
        return modes, np.zeros(k)
    bt = Vinv @ b
    bZ = bt[Z][:, None]
    if not np.all(np.isfinite(bt)):
        raise RiccatiFailure("non-finite modal input (a defective matrix)")
    if np.min(np.abs(bZ)) <= 1e-12 * np.max(np.abs(bt)):
        raise RiccatiFailure("a marginal mode is not reachable")
    LZ = np.diag(lam[Z])
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            XZ = solve_continuous_are(LZ, bZ, np.eye(Z.size), np.array([[r]]))
    except (np.linalg.LinAlgError, ValueError):
        raise RiccatiFailure("no stabilising start for the marginal modes") from None
    kZ = (bZ.conj().T @ XZ / r).ravel()
    mu, Y = np.linalg.eig(LZ - bZ @ kZ[None, :])
    if np.max(mu.real) >= 0:
        raise RiccatiFailure("the marginal modes could not be stabilised")
    R = np.setdiff1d(np.arange(k), Z)
    WZ = np.zeros((k, Z.size), dtype=complex)
    WZ[Z, :] = Y
    WZ[R, :] = bt[R][:, None] * (kZ @ Y)[None, :] / (lam[R][:, None] - mu[None, :])
    Winv = np.linalg.inv(WZ[Z, :])
    V2, Vinv2, lam2 = V.copy(), Vinv.copy(), lam.copy()
    V2[:, Z] = V @ WZ
    rowsZ = Winv @ Vinv[Z, :]
    Vinv2[Z, :] = rowsZ
    Vinv2[R, :] -= WZ[R, :] @ rowsZ
    lam2[Z] = mu
    pair = modes.pair.copy()
    pair[Z] = _marginal_pairing(mu, Z)
    _symmetrise(lam2, V2, Vinv2, Z, pair)
    k0 = np.real(kZ @ Vinv[Z, :])
    return Modes(lam2, V2, Vinv2, pair), k0


@dataclass(frozen=True)
class CareGain:
    """Result of :func:`care_gain`.

    Attributes
    ----------
    K : ndarray, shape (k,)
        ``bᵀ X / r``.
    residual : float
        Probe estimate of the relative CARE residual [-].
    proven_stable : bool
        ``X̃`` positive definite (with a positive definite ``Q + r KᵀK`` this proves ``A − b K`` stable).
    steps : int
        Kleinman steps taken.
    """

    K: np.ndarray
    residual: float
    proven_stable: bool
    steps: int


def _apply_weight(Q, Y: np.ndarray) -> np.ndarray:
    """``Q Y`` for a dense ``Q`` or a factored ``(F, W)`` meaning ``F W Fᵀ``."""
    if isinstance(Q, tuple):
        F = np.asarray(Q[0], dtype=float)
        return F @ (np.atleast_2d(Q[1]) @ (F.T @ Y))
    return np.asarray(Q, dtype=float) @ Y


def _weight_modal(modes: Modes, Q) -> np.ndarray:
    """``Vᴴ Q V`` for a dense ``Q`` or a factored ``(F, W)`` meaning ``F W Fᵀ`` (O(k² rank))."""
    V = modes.V
    if isinstance(Q, tuple):
        F, W = Q
        FV = np.asarray(F, dtype=float).T @ V
        return FV.conj().T @ (np.atleast_2d(W) @ FV)
    return V.conj().T @ _apply_weight(Q, V)


def _lyapunov_p(E, GP, bt, q0, c0, kt, r):
    """``p = X̃ b̃`` of the Kleinman Lyapunov equation of the gain ``κ = κ̃ + c₀`` (module docstring).

    The k × k system is equilibrated (rows, then columns, by their largest entry) before the LU solve:
    the factors ``1/(λ̄_i + λ_j)`` span many decades on a stiff string, and unscaled the solution loses
    ``cond``-many digits (lab rig: gain error 5e-7 unscaled, 4e-13 scaled).
    """
    kap = kt + c0
    m = q0 + r * kap.conj() * (E @ (kap * bt))
    if not np.any(kt):
        return -m  # κ̃ = 0: the Lyapunov equation of the start is diagonal
    M = -kt.conj()[:, None] * GP
    M[np.diag_indices(kt.size)] += 1.0 - E @ (kt * bt)
    dr = 1.0 / np.max(np.abs(M), axis=1)
    M *= dr[:, None]
    dc = 1.0 / np.max(np.abs(M), axis=0)
    M *= dc[None, :]
    return dc * np.linalg.solve(M, -m * dr)


def _kleinman(lam, bt, pair, Qt, c0, r):
    """Newton (Kleinman) steps in modal coordinates from the stabilising gain ``κ = c₀``.

    Plain steps (``X_{j+1}`` solves the Lyapunov equation of ``K_j``): every iterate stays stabilising
    and the gains converge monotonically (Kleinman 1968).  An exact line search (Benner & Byers 1998)
    was tried: on the lab rig's Kalman equation its first step of length 2 left the stabilising set
    and the iteration converged to another solution, so the steps are not shortened or stretched.

    Returns ``(X̃, gain κ = pᴴ / r, steps)``.
    """
    k = lam.size
    E = 1.0 / (lam.conj()[:, None] + lam[None, :])
    q0 = (E * Qt) @ bt
    GP = (E * bt[None, :])[:, pair]
    kt = np.zeros(k, dtype=complex)
    prev = np.inf
    for step in range(1, MAX_STEPS + 1):
        p = _lyapunov_p(E, GP, bt, q0, c0, kt, r)
        new = p.conj() / r - c0
        change = float(np.linalg.norm(new - kt) / max(np.linalg.norm(new + c0), 1e-300))
        if not np.isfinite(change):
            raise RiccatiFailure("non-finite Kleinman step")
        if change <= GAIN_TOL or (change <= STALL_FROM and change > 0.5 * prev):
            return _modal_solution(E, Qt, p, kt, c0, r), new + c0, step
        kt = new
        prev = change
    raise RiccatiFailure("the Kleinman iteration did not converge")


def _modal_solution(E, Qt, p, kt, c0, r):
    """``X̃`` of the Lyapunov equation of the gain ``κ̃ + c₀`` whose ``X̃ b̃`` is ``p`` (Hermitian)."""
    kap = kt + c0
    M = Qt + r * np.outer(kap.conj(), kap) - np.outer(kt.conj(), p.conj()) - np.outer(p, kt)
    Xt = -M * E
    return 0.5 * (Xt + Xt.conj().T)


def _probe_residual(A, b, Q, r, modes: Modes, Xt) -> float:
    """Relative CARE residual on :data:`PROBES` random vectors (``X z = V⁻ᴴ X̃ V⁻¹ z``)."""
    k = A.shape[0]
    Zp = np.random.default_rng(20261218).standard_normal((k, PROBES))
    Vinv = modes.Vinv

    def X_of(Y):
        return np.real(Vinv.conj().T @ (Xt @ (Vinv @ Y)))

    XZ = X_of(Zp)
    XAZ = X_of(A @ Zp)
    Xb = X_of(b[:, None])[:, 0]
    QZ = _apply_weight(Q, Zp)
    AtXZ = A.T @ XZ
    XGXZ = np.outer(Xb, b @ XZ) / r
    res = AtXZ + XAZ - XGXZ + QZ
    scale = np.linalg.norm(QZ) + np.linalg.norm(AtXZ) + np.linalg.norm(XAZ) + np.linalg.norm(XGXZ)
    return float(np.linalg.norm(res) / max(scale, 1e-300))


def care_gain(A: np.ndarray, b: np.ndarray, Q, r: float, modes: Modes | None = None,
              prove_stable: bool = True) -> CareGain:
    """Gain ``K = bᵀ X / r`` of the stabilising solution of ``Aᵀ X + X A − X b bᵀ X / r + Q = 0``.

    Parameters
    ----------
    A : ndarray, shape (k, k)
    b : ndarray, shape (k,)
        The one input column.
    Q : ndarray, shape (k, k), or tuple (F, W)
        Symmetric PSD weight, or its factors ``F W Fᵀ`` (F: k × p, W: p × p).
    r : float
        Input weight, > 0.
    modes : Modes, optional
        The decomposition of ``A`` (default :func:`modes_of`).
    prove_stable : bool
        Try the Cholesky factor of ``X̃`` (O(k³/3)) for :attr:`CareGain.proven_stable`; False leaves it
        False (a caller that does not use it: the Kalman design).

    Returns
    -------
    CareGain

    Raises
    ------
    RiccatiFailure
        No modal route (a defective matrix, an unreachable marginal mode), no convergence, or a
        residual above :data:`~stickslip.control.riccati.RESIDUAL_MAX`.
    """
    A = np.asarray(A, dtype=float)
    b = np.asarray(b, dtype=float).ravel()
    modes = modes if modes is not None else modes_of(A)
    shifted, k0 = stabilising_start(modes, b, r)
    bt = shifted.Vinv @ b
    c0 = k0 @ shifted.V
    Qt = _weight_modal(shifted, Q)
    Xt, kappa, steps = _kleinman(shifted.lam, bt, shifted.pair, Qt, c0, r)
    K = np.real(kappa @ shifted.Vinv)
    residual = _probe_residual(A, b, Q, r, shifted, Xt)
    if not residual <= RESIDUAL_MAX:
        raise RiccatiFailure(f"modal route: relative residual {residual:.3g} > {RESIDUAL_MAX:g}")
    proven = False
    if prove_stable:
        try:
            np.linalg.cholesky(Xt)
            proven = True
        except np.linalg.LinAlgError:
            pass
    return CareGain(K=K, residual=residual, proven_stable=proven, steps=steps)
