"""Continuous algebraic Riccati equations of long strings by the matrix sign function.

Since the modal Kleinman route (:mod:`stickslip.control.modal_riccati`) this is the
second route for long strings: taken when the modal one fails (a defective matrix,
a residual above :data:`RESIDUAL_MAX`).

The LQR gain (11) and the Kalman–Bucy gain of a refined string need the
stabilising solution ``X = Xᵀ ≥ 0`` of

    Aᵀ X + X A − X B R⁻¹ Bᵀ X + Q = 0.

For a few dozen states :func:`control.lqr` / :func:`control.lqe` (scipy's
generalised-Schur method on the extended pencil) are used as before.  For
hundreds to thousands of states that method costs ``≈ 60 k³`` flops of
Hessenberg-QZ sweeps, which run at memory speed; the Newton iteration for the
sign of the Hamiltonian ``H = [[A, −G], [−Q, −Aᵀ]]`` (``G = B R⁻¹ Bᵀ``) costs
one LU inversion (``2 (2k)³`` flops, BLAS-3, both cores) per step and needs
about ten steps:

    Z₀ = H,   Z_{j+1} = (Z_j / c_j + c_j Z_j⁻¹) / 2,   c_j = |det Z_j|^{1/(2k)}

(determinantal scaling).  ``S = sign(H)`` maps the stable invariant subspace
``[I; X]`` to its negative, so ``[S₁₂; S₂₂ + I] X = −[S₁₁ + I; S₂₁]``
(least squares by QR, then symmetrised).  References: J. D. Roberts, "Linear model
reduction and solution of the algebraic Riccati equation by use of the sign
function", Int. J. Control 32 (1980) 677–687; R. Byers, "Solving the algebraic
Riccati equation with the matrix sign function", Linear Algebra Appl. 85
(1987) 267–279; N. J. Higham, *Functions of Matrices* (SIAM 2008), §5.3, §5.5
and §2.4.

On long strings the sign solution of the Kalman equation has a relative
residual far above its error (n = 256: it agrees with scipy's solution to
1.6e-12 with residual 1.4e-9; n = 1 024 elements, 2 047 states: residual
2.0e-6 — round-off of the stiff links' entries ``k / J`` ~ 7e5 in ``A`` times
the small entries of ``X``).  Such a solution is then refined by
Newton's method for the CARE (D. L. Kleinman, "On an iterative technique for
Riccati equation computations", IEEE Trans. Autom. Control 13 (1968)
114–115): with ``A_c = A − G X`` and the residual ``Res(X)``,

    A_cᵀ Δ + Δ A_c = −Res(X),   X ← X + Δ,

a Lyapunov equation, solved by the sign function as well (:func:`lyapunov_sign`:
one k × k inversion and two products per step, BLAS-3 like the Riccati
iteration, instead of Bartels–Stewart's Schur form and level-2 triangular
Sylvester sweeps: 75–94 s at k = 2 047 under load); ``Res(X + Δ) = −Δ G Δ`` is
second order: at n = 1 024 one step brings 2.0e-6 to 1.8e-11 (measured with a
Bartels–Stewart step) and the design no longer falls back to the dense route
(Kalman 119 s instead of 893 s, ``benchmarks/bench_size.py``).

Every solution is accepted only with a small relative residual
(:data:`RESIDUAL_MAX`); otherwise the caller falls back to the dense method.
"""

from __future__ import annotations

import numpy as np

#: From this many states on the long-string routes (:mod:`stickslip.control.modal_riccati`, then
#: :func:`solve_care`) are used instead of the dense generalised-Schur route.
SIGN_MIN_STATES = 128
#: Largest accepted relative CARE residual ``‖Res‖_F / (‖Q‖_F + ‖AᵀX‖_F + ‖XA‖_F + ‖XGX‖_F)`` [-]:
#: measured 1e-13 (n = 4) to 1.4e-9 (n = 256); a failed iteration leaves O(1).
RESIDUAL_MAX = 1e-7
#: A sign solution whose residual exceeds :data:`RESIDUAL_MAX` but not this is refined by Newton steps [-].
NEWTON_FROM = 1e-3
#: At most this many Newton (Kleinman) refinement steps [-].
NEWTON_MAX_STEPS = 2
#: Newton steps stop when ``‖Z_{j+1} − Z_j‖₁ ≤ SIGN_TOL ‖Z_{j+1}‖₁``; one more step is then taken [-].
SIGN_TOL = 1e-10
#: At most this many Newton steps [-].
SIGN_MAX_STEPS = 60


class RiccatiFailure(ArithmeticError):
    """The sign iteration did not converge or left a large residual (the caller uses the dense route)."""


def _inverse_and_logdet(Z: np.ndarray) -> tuple[np.ndarray, float]:
    """``Z⁻¹`` (LAPACK getrf + getri) and ``log |det Z|`` from the same LU factors."""
    from scipy.linalg import lapack

    lu, piv, info = lapack.dgetrf(Z)
    if info != 0:
        raise RiccatiFailure("singular iterate: the Hamiltonian has eigenvalues on the imaginary axis")
    logdet = float(np.sum(np.log(np.abs(np.diag(lu)))))
    work, _ = lapack.dgetri_lwork(Z.shape[0])  # the blocked inversion needs its workspace (default: unblocked)
    inv, info = lapack.dgetri(lu, piv, lwork=int(work))
    if info != 0:
        raise RiccatiFailure("singular iterate")
    return inv, logdet


def _sign_step(Z: np.ndarray, scaling: bool) -> tuple[np.ndarray, np.ndarray, float, float]:
    """One Newton step of the sign iteration, ``Z ← (Z / c + c Z⁻¹) / 2`` with the determinantal scaling
    ``c = |det Z|^{1/N}`` (Byers 1987) or ``c = 1``: ``(new Z, Z⁻¹ of the old Z, c, relative change)``."""
    inv, logdet = _inverse_and_logdet(Z)
    c = float(np.exp(logdet / Z.shape[0])) if scaling else 1.0
    Z_new = 0.5 * (Z / c + c * inv)
    change = np.linalg.norm(Z_new - Z, 1) / max(np.linalg.norm(Z_new, 1), 1e-300)
    return np.asfortranarray(Z_new), inv, c, float(change)


def matrix_sign(H: np.ndarray) -> np.ndarray:
    """Sign of a matrix without imaginary-axis eigenvalues (scaled Newton iteration).

    Parameters
    ----------
    H : ndarray, shape (N, N)

    Returns
    -------
    ndarray, shape (N, N)
        ``sign(H)``: eigenvalues ±1, same invariant subspaces as ``H``.

    Raises
    ------
    RiccatiFailure
        No convergence within :data:`SIGN_MAX_STEPS` steps or a singular iterate.
    """
    Z = np.array(H, dtype=float, order="F")
    scaling = True
    for _ in range(SIGN_MAX_STEPS):
        Z, _, _, change = _sign_step(Z, scaling)
        if not np.isfinite(change):
            break
        if change <= SIGN_TOL:
            inv, _ = _inverse_and_logdet(Z)  # quadratic convergence: one more step reaches round-off
            return 0.5 * (Z + inv)
        if change < 1e-2:
            scaling = False  # near convergence scaling only slows the quadratic phase (Higham §5.5)
    raise RiccatiFailure("the sign iteration did not converge")


def lyapunov_sign(A: np.ndarray, W: np.ndarray) -> np.ndarray:
    """Solution ``X = Xᵀ`` of ``Aᵀ X + X A + W = 0`` for a stable ``A`` by the matrix sign function.

    The sign of ``[[A, 0], [W, −Aᵀ]]`` is ``[[−I, 0], [2X, I]]``; its Newton iteration keeps the
    block structure (Roberts 1980; P. Benner & E. S. Quintana-Ortí, "Solving stable generalized
    Lyapunov equations with the matrix sign function", Numer. Algorithms 20 (1999) 75–100)::

        A_{j+1} = (A_j / c_j + c_j A_j⁻¹) / 2,   W_{j+1} = (W_j / c_j + c_j A_j⁻ᵀ W_j A_j⁻¹) / 2,

    ``c_j = |det A_j|^{1/k}`` until ``A_j`` is near ``−I``; then ``X = W_∞ / 2``.

    Parameters
    ----------
    A : ndarray, shape (k, k)
        Every eigenvalue in the open left half-plane.
    W : ndarray, shape (k, k)
        Symmetric.

    Returns
    -------
    ndarray, shape (k, k)
        Symmetric ``X``.

    Raises
    ------
    RiccatiFailure
        ``A`` singular or the iteration did not converge (``A`` not stable).
    """
    Z = np.array(A, dtype=float, order="F")
    Wj = 0.5 * (np.asarray(W, dtype=float) + np.asarray(W, dtype=float).T)
    k = Z.shape[0]
    scaling = True
    for _ in range(SIGN_MAX_STEPS):
        Z, inv, c, change = _sign_step(Z, scaling)
        Wj = 0.5 * (Wj / c + c * (inv.T @ Wj @ inv))
        Wj = 0.5 * (Wj + Wj.T)
        if not np.isfinite(change):
            break
        if change <= SIGN_TOL:
            inv, _ = _inverse_and_logdet(Z)  # one more step reaches round-off (quadratic convergence)
            Wj = 0.5 * (Wj + inv.T @ Wj @ inv)
            if np.linalg.norm(Z + np.eye(k), 1) > 1e-6 * k:
                raise RiccatiFailure("the Lyapunov sign iteration did not reach -I: the matrix is not stable")
            return 0.25 * (Wj + Wj.T)
        if change < 1e-2:
            scaling = False
    raise RiccatiFailure("the Lyapunov sign iteration did not converge")


def care_residual(A: np.ndarray, G: np.ndarray, Q: np.ndarray, X: np.ndarray) -> float:
    """Relative residual of ``Aᵀ X + X A − X G X + Q = 0`` in the Frobenius norm [-]."""
    AX = A.T @ X
    XGX = X @ G @ X
    res = AX + AX.T - XGX + Q
    scale = np.linalg.norm(Q) + 2.0 * np.linalg.norm(AX) + np.linalg.norm(XGX)
    return float(np.linalg.norm(res) / max(scale, 1e-300))


def solve_care(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Stabilising solution of ``Aᵀ X + X A − X B R⁻¹ Bᵀ X + Q = 0`` by the matrix sign function.

    Parameters
    ----------
    A : ndarray, shape (k, k)
    B : ndarray, shape (k, p)
    Q : ndarray, shape (k, k)
        Symmetric positive semi-definite.
    R : ndarray, shape (p, p)
        Symmetric positive definite.

    Returns
    -------
    ndarray, shape (k, k)
        ``X = Xᵀ`` with ``A − B R⁻¹ Bᵀ X`` stable.

    Raises
    ------
    RiccatiFailure
        The iteration failed or the residual exceeds :data:`RESIDUAL_MAX`.
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float).reshape(A.shape[0], -1)
    Q = 0.5 * (np.asarray(Q, dtype=float) + np.asarray(Q, dtype=float).T)
    R = np.atleast_2d(np.asarray(R, dtype=float))
    k = A.shape[0]
    G = B @ np.linalg.solve(R, B.T)
    G = 0.5 * (G + G.T)
    H = np.block([[A, -G], [-Q, -A.T]])
    S = matrix_sign(H)
    lhs = np.vstack([S[:k, k:], S[k:, k:] + np.eye(k)])
    rhs = -np.vstack([S[:k, :k] + np.eye(k), S[k:, :k]])
    from scipy.linalg import solve_triangular

    q, r = np.linalg.qr(lhs)  # least squares by Householder QR (BLAS-3), not by an SVD
    X = solve_triangular(r, q.T @ rhs)
    X = 0.5 * (X + X.T)
    if not np.all(np.isfinite(X)):
        raise RiccatiFailure("non-finite solution")
    residual = care_residual(A, G, Q, X)
    if RESIDUAL_MAX < residual <= NEWTON_FROM:
        X, residual = newton_refine(A, G, Q, X)
    if residual > RESIDUAL_MAX:
        raise RiccatiFailure(f"relative residual {residual:.3g} > {RESIDUAL_MAX:g}")
    return X


def newton_refine(A: np.ndarray, G: np.ndarray, Q: np.ndarray, X: np.ndarray,
                  steps: int = NEWTON_MAX_STEPS) -> tuple[np.ndarray, float]:
    """Newton (Kleinman 1968) steps on ``Aᵀ X + X A − X G X + Q = 0`` from an approximate solution.

    Each step solves the Lyapunov equation ``(A − G X)ᵀ Δ + Δ (A − G X) = −Res(X)``
    (:func:`lyapunov_sign`) and sets
    ``X ← X + Δ``; the new residual is ``−Δ G Δ`` (quadratic convergence).  Stops
    early once the residual is below :data:`RESIDUAL_MAX` / 100 or stops decreasing.

    Parameters
    ----------
    A, G, Q : ndarray, shape (k, k)
        ``G = B R⁻¹ Bᵀ`` and ``Q`` symmetric.
    X : ndarray, shape (k, k)
        Symmetric approximate stabilising solution (``A − G X`` stable).
    steps : int
        Largest number of Newton steps.

    Returns
    -------
    X : ndarray, shape (k, k)
        The refined symmetric solution (the input if no step improved it).
    residual : float
        Its relative residual (:func:`care_residual`) [-].
    """
    best, best_res = X, care_residual(A, G, Q, X)
    for _ in range(steps):
        GX = G @ best
        AX = A.T @ best
        res = AX + AX.T - best @ GX + Q
        try:
            delta = lyapunov_sign(A - GX, res)
        except RiccatiFailure:
            break
        trial = best + delta
        trial_res = care_residual(A, G, Q, trial) if np.all(np.isfinite(trial)) else np.inf
        if not trial_res < best_res:
            break
        best, best_res = trial, trial_res
        if best_res <= 0.01 * RESIDUAL_MAX:
            break
    return best, best_res


#: Environment variable that fixes the BLAS threads of the large designs (default: :func:`design_threads`).
THREADS_ENV = "STICKSLIP_BLAS_THREADS"


def design_threads() -> int:
    """BLAS threads for a large design: the idle cores, at least one.

    OpenBLAS threads wait for each other at every blocked step; when the
    cores are shared with other processes (load average ≥ cores) a second
    thread makes an LU inversion several times slower instead of faster
    (measured in ``benchmarks/bench_size.py``), so only the cores the load
    leaves free are used.  ``STICKSLIP_BLAS_THREADS`` overrides the choice.
    """
    import os

    fixed = os.environ.get(THREADS_ENV, "").strip()
    if fixed.isdigit() and int(fixed) > 0:
        return int(fixed)
    cores = os.cpu_count() or 1
    try:
        load = os.getloadavg()[0]
    except OSError:  # no load average on this platform
        load = 0.0
    return max(1, min(cores, int(cores - load + 0.5)))


def blas_threads(threads: int | None = None):
    """Context that limits the BLAS threads to ``threads`` (default :func:`design_threads`)."""
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=threads or design_threads(), user_api="blas")


def solve_care_threads(A, B, Q, R, threads: int | None = None) -> np.ndarray:
    """:func:`solve_care` with the BLAS threads limited to ``threads`` (default :func:`design_threads`)."""
    with blas_threads(threads):
        return solve_care(A, B, Q, R)
