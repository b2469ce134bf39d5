"""State-feedback gains of the tracking controller: augmented plant (7) and LQR (11).

The plant (5) and the internal model (6) form the augmented plant (7)::

    x̄ = [x; x_c],   x̄̇ = Ā x̄ + B̄ u + B̄1 d + [0; B_c] r,

    Ā = [[A, 0], [−B_c C, A_c]],   B̄ = [B; 0],   B̄1 = [B1; 0].

The LQR of (Ā, B̄) with weights ``Q`` (size m + q) and ``R`` gives the gain
``K̄`` of ``u = −K̄ x̄``.  The paper writes the law as (8)/(10),
``u = −K_S x + K_R x_c``, so ``K̄ = [K_S, −K_R]``: **K_R is minus the last
q entries of K̄** (with the paper's Q, R: K̄ ends with −1000, K_R = +1000).

The Riccati equation is solved by :func:`control.lqr`; controllability is
checked with :func:`control.ctrb` and, where the Krylov matrix is too badly
conditioned to decide (long refined strings), with the PBH eigenvector test.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from stickslip.control.internal_model import InternalModel
from stickslip.errors import fail
from stickslip.model.statespace import Plant

#: Relative tolerance of the PBH rank tests [-].
PBH_TOL = 1e-9
#: Krylov matrices whose singular-value ratio exceeds this are accepted as full rank [-].
KRYLOV_COND_OK = 1e-8
#: From this many states on the Krylov test is skipped (its matrix overflows or is numerically singular
#: for every chain that long: ratio ≪ KRYLOV_COND_OK already at 21 states) and the PBH test decides [-].
KRYLOV_MAX_STATES = 128


def augmented_plant(plant: Plant, internal_model: InternalModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Matrices of the augmented plant (7).

    Parameters
    ----------
    plant : Plant
        Drillstring state-space model (5), m states.
    internal_model : InternalModel
        Internal model (6), q states.

    Returns
    -------
    A_bar : ndarray, shape (m + q, m + q)
        ``[[A, 0], [−B_c C, A_c]]`` [1/s].
    B_bar : ndarray, shape (m + q,)
        ``[B; 0]``, top-drive torque input [1/(kg·m²)].
    B1_bar : ndarray, shape (m + q,)
        ``[B1; 0]``, bit torque input [1/(kg·m²)].
    """
    m, q = plant.m, internal_model.q
    A_bar = np.block(
        [
            [plant.A, np.zeros((m, q))],
            [-np.outer(internal_model.B_c, plant.C), internal_model.A_c],
        ]
    )
    B_bar = np.concatenate([plant.B, np.zeros(q)])
    B1_bar = np.concatenate([plant.B1, np.zeros(q)])
    return A_bar, B_bar, B1_bar


def reference_input(plant: Plant, internal_model: InternalModel) -> np.ndarray:
    """Input vector ``[0; B_c]`` of the reference ``r`` [rad/s] in the augmented plant."""
    return np.concatenate([np.zeros(plant.m), internal_model.B_c])


def unreachable_modes(A: np.ndarray, B: np.ndarray, only_unstable: bool = False,
                      eigenvalues: np.ndarray | None = None) -> list[complex]:
    """Eigenvalues of ``A`` that the inputs ``B`` cannot move.

    First the Kalman test on :func:`control.ctrb`: a well-conditioned,
    full-rank Krylov matrix proves controllability.  Otherwise each
    eigenvalue is checked with the PBH test
    ``σ_min([λI − A, B̂]) > PBH_TOL (1 + ‖A‖)`` with unit-norm input columns
    ``B̂`` (the Krylov matrix of a long chain is numerically singular even
    when the pair is controllable).

    Parameters
    ----------
    A : ndarray, shape (k, k)
    B : ndarray, shape (k,) or (k, p)
    only_unstable : bool
        Only report modes with ``Re λ >= 0`` (stabilisability instead of
        controllability).
    eigenvalues : ndarray, optional
        The eigenvalues of ``A`` when already known (a long string's modal
        decomposition); otherwise computed.

    Returns
    -------
    list of complex
        The unreachable eigenvalues (empty when the pair is controllable or,
        with ``only_unstable``, stabilisable).
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float).reshape(A.shape[0], -1)
    k = A.shape[0]
    norms = np.linalg.norm(B, axis=0)
    B_hat = B / np.where(norms > 0, norms, 1.0)
    if k < KRYLOV_MAX_STATES and _krylov_full_rank(A, B_hat):
        return []
    # the PBH test on the balanced pair (D⁻¹ A D, D⁻¹ B, diagonal D: same eigenvalues and ranks): on a stiff
    # lab rig ‖A‖ is ~1e9 1/s before and ~4e6 after, and σ_min of a detectable mode 0.02 before, 1.0 after
    from scipy.linalg import matrix_balance

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # scipy casts the unused permutation's NaNs
        A, (dscale, _) = matrix_balance(A, permute=False, separate=True)
    B_hat = B_hat / dscale[:, None]
    B_hat = B_hat / np.where(np.linalg.norm(B_hat, axis=0) > 0, np.linalg.norm(B_hat, axis=0), 1.0)
    scale = 1.0 + _two_norm(A)
    bad = []
    # a mode counts as stable when its real part is below the eigenvalue's rounding floor (64 eps ‖A‖) plus
    # PBH_TOL of its own size; the band PBH_TOL ‖A‖ alone called lightly damped but clearly stable modes of a
    # stiff lab rig marginal (‖A‖ ≈ 3e9 unbalanced: every |Re λ| < 3 1/s) and sent them to the SVD test
    stable_below = 64.0 * np.finfo(float).eps * scale
    for lam in (np.linalg.eigvals(A) if eigenvalues is None else eigenvalues):
        if only_unstable and lam.real < -(stable_below + PBH_TOL * (1.0 + abs(lam))):
            continue
        pbh = np.column_stack([lam * np.eye(k) - A, B_hat])
        if np.linalg.svd(pbh, compute_uv=False)[-1] <= PBH_TOL * scale:
            bad.append(complex(lam))
    return bad


def _krylov_full_rank(A: np.ndarray, B_hat: np.ndarray) -> bool:
    """Kalman's test: the Krylov matrix ``[B, AB, …, A^{k−1}B]`` (as :func:`control.ctrb`) is well-conditioned."""
    k, p = B_hat.shape
    C = np.zeros((k, k * p))
    C[:, :p] = B_hat
    with np.errstate(over="ignore", invalid="ignore"):
        for i in range(1, k):
            C[:, i * p:(i + 1) * p] = np.dot(A, C[:, (i - 1) * p:i * p])
    if not np.all(np.isfinite(C)):  # a long chain overflows the Krylov matrix: the PBH test decides
        return False
    try:
        krylov = np.linalg.svd(C, compute_uv=False)
    except np.linalg.LinAlgError:
        return False
    return bool(krylov[0] > 0 and krylov[-1] / krylov[0] > KRYLOV_COND_OK and np.sum(krylov > 0) >= k)


def _two_norm(A: np.ndarray) -> float:
    """``‖A‖₂``: exact (SVD) for small matrices, power iteration on ``AᵀA`` (to 1e-6) for large ones.

    It only scales the PBH tolerance, so six digits are plenty; the SVD of a
    2 000-state matrix would cost more than the rest of the test.
    """
    if A.shape[0] < KRYLOV_MAX_STATES:
        return float(np.linalg.norm(A, 2))
    x = np.random.default_rng(0).standard_normal(A.shape[1])
    sigma = 0.0
    for _ in range(500):
        y = A.T @ (A @ x)
        new = float(np.sqrt(np.linalg.norm(y)))
        x = y / max(np.linalg.norm(y), 1e-300)
        if abs(new - sigma) <= 1e-6 * new:
            return new
        sigma = new
    return sigma


def weight_matrix(value, size: int, field: str, positive_definite: bool = False) -> np.ndarray:
    """Validated symmetric positive (semi-)definite weight or covariance matrix.

    Parameters
    ----------
    value : float, sequence of float or 2-D array
        A scalar (``value · I``), a diagonal given as a list of ``size``
        entries, or a full ``size × size`` matrix.
    size : int
        Required dimension.
    field : str
        Name used in error messages.
    positive_definite : bool
        Require ``> 0`` instead of ``>= 0``.

    Returns
    -------
    ndarray, shape (size, size)
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise fail(field, "must be a number, a diagonal list or a square matrix", value) from None
    if arr.ndim == 0:
        arr = float(arr) * np.eye(size)
    elif arr.ndim == 1:
        if arr.size != size:
            raise fail(field, f"a diagonal needs {size} entries", arr.size)
        arr = np.diag(arr)
    elif arr.ndim == 2:
        if arr.shape != (size, size):
            raise fail(field, f"must be {size}x{size}", arr.shape)
    else:
        raise fail(field, "must be a number, a diagonal list or a square matrix", arr.shape)
    if not np.all(np.isfinite(arr)):
        raise fail(field, "must be finite", arr.tolist())
    if not np.allclose(arr, arr.T, rtol=1e-10, atol=1e-12 * max(1.0, np.abs(arr).max())):
        raise fail(field, "must be symmetric", arr.tolist())
    arr = 0.5 * (arr + arr.T)
    eig = np.linalg.eigvalsh(arr)
    floor = 1e-12 * max(1.0, float(np.abs(eig).max()))
    if positive_definite and eig.min() <= floor:
        raise fail(field, "must be positive definite", [float(e) for e in eig])
    if eig.min() < -floor:
        raise fail(field, "must be positive semi-definite (an eigenvalue is negative)", [float(e) for e in eig])
    return arr


@dataclass(frozen=True)
class TrackingGains:
    """Gains of the tracking law ``u = −K_S x̂ + K_R x_c`` (eq. 10).

    Attributes
    ----------
    K_S : ndarray, shape (m,)
        State-feedback gain [N·m per state unit: N·m·s/rad on speeds, N·m/rad on twists].
    K_R : ndarray, shape (q,)
        Internal-model gain [N·m/rad for the step model].
    method : str
        ``"lqr"`` or ``"explicit"``.
    Q : ndarray or None
        LQR state weight (m + q square), when designed.
    R : float or None
        LQR input weight [1/(N·m)²], when designed.
    """

    K_S: np.ndarray
    K_R: np.ndarray
    method: str = "explicit"
    Q: np.ndarray | None = field(default=None, repr=False)
    R: float | None = None

    def __post_init__(self) -> None:
        K_S = _gain_vector(self.K_S, "gains.K_S")
        K_R = _gain_vector(self.K_R, "gains.K_R")
        for arr in (K_S, K_R):
            arr.setflags(write=False)
        object.__setattr__(self, "K_S", K_S)
        object.__setattr__(self, "K_R", K_R)

    @classmethod
    def explicit(
        cls,
        K_S,
        K_R,
        plant: Plant | None = None,
        internal_model: InternalModel | None = None,
    ) -> "TrackingGains":
        """Gains given as numbers, e.g. the paper's printed (12).

        Parameters
        ----------
        K_S : sequence of float
            State-feedback gain, m entries.
        K_R : float or sequence of float
            Internal-model gain, q entries (a scalar for the step model).
        plant : Plant, optional
            When given, ``len(K_S)`` must equal its m.
        internal_model : InternalModel, optional
            When given, ``len(K_R)`` must equal its q.
        """
        gains = cls(K_S=K_S, K_R=K_R, method="explicit")
        gains.check(plant, internal_model)
        return gains

    def check(self, plant: Plant | None = None, internal_model: InternalModel | None = None) -> None:
        """Raise :class:`StickslipInputError` when the sizes do not fit the plant / internal model."""
        if plant is not None and self.K_S.size != plant.m:
            raise fail("gains.K_S", f"needs m = {plant.m} entries for this plant", self.K_S.size)
        if internal_model is not None and self.K_R.size != internal_model.q:
            raise fail("gains.K_R", f"needs q = {internal_model.q} entries for this internal model", self.K_R.size)

    @property
    def K_bar(self) -> np.ndarray:
        """Gain of ``u = −K̄ x̄`` on the augmented state: ``[K_S, −K_R]``."""
        return np.concatenate([self.K_S, -self.K_R])

    def to_dict(self) -> dict[str, object]:
        """Plain values for summaries."""
        out: dict[str, object] = {"method": self.method, "K_S": self.K_S.tolist(), "K_R": self.K_R.tolist()}
        if self.Q is not None:
            out["Q"] = self.Q.tolist()
            out["R"] = self.R
        return out


def _gain_vector(value, field: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float).ravel()
    except (TypeError, ValueError):
        raise fail(field, "must be a number or a list of numbers", value) from None
    if arr.size == 0:
        raise fail(field, "must not be empty", list(arr))
    if not np.all(np.isfinite(arr)):
        raise fail(field, "must be finite", arr.tolist())
    return arr.copy()


def check_stabilisable(plant: Plant, internal_model: InternalModel, modes=None) -> None:
    """Raise :class:`StickslipInputError` unless (Ā, B̄) is stabilisable.

    A mode of the internal model that coincides with a transmission zero of
    the plant (top torque → top speed) cannot be driven by ``u``; neither can
    an unstable plant mode that ``B`` does not reach.  ``modes``: the augmented
    plant's decomposition when the caller has it (long strings), for its eigenvalues.
    """
    A_bar, B_bar, _ = augmented_plant(plant, internal_model)
    if modes is None:
        modes = _augmented_modes(plant, internal_model)
    bad = unreachable_modes(A_bar, B_bar, only_unstable=True, eigenvalues=None if modes is None else modes.lam)
    if bad:
        modes = [f"{z.real:.6g}{z.imag:+.6g}j" for z in bad]
        raise fail(
            "lqr.plant",
            "augmented pair (A_bar, B_bar) is not stabilisable; marginal/unstable modes the top torque cannot move",
            modes,
        )


def _augmented_modes(plant: Plant, internal_model: InternalModel):
    """Modal decomposition of the augmented plant (7) from the plant's (cached, shared with the Kalman
    design), or None below :data:`~stickslip.control.riccati.SIGN_MIN_STATES` states or without one."""
    from stickslip.control import modal_riccati
    from stickslip.control.riccati import SIGN_MIN_STATES, RiccatiFailure

    if plant.m + internal_model.q < SIGN_MIN_STATES:
        return None
    try:
        return modal_riccati.block_lower_modes(modal_riccati.modes_of(plant.A),
                                               -np.outer(internal_model.B_c, plant.C), internal_model.A_c)
    except (RiccatiFailure, np.linalg.LinAlgError):
        return None


def closed_loop_matrix(plant: Plant, internal_model: InternalModel, gains: TrackingGains) -> np.ndarray:
    """State-feedback closed loop ``Ā − B̄ K̄`` of the augmented plant (full state measured) [1/s]."""
    gains.check(plant, internal_model)
    A_bar, B_bar, _ = augmented_plant(plant, internal_model)
    return A_bar - np.outer(B_bar, gains.K_bar)


def default_lqr_weights(plant: Plant, internal_model: InternalModel) -> tuple[np.ndarray, float]:
    """Energy-based LQR weights for any n (the default of ``method = "lqr"`` without ``Q``/``R``).

    ``x̄ᵀ Q x̄ = Σ J_i ω_i² + Σ k_j θ_j² + J_tot ω₁² Σ z²`` — twice the kinetic
    plus elastic energy of the string [J], plus the internal-model states
    weighted like the twist of a spring of stiffness ``J_tot ω₁²`` (the rigid
    string on its first elastic frequency ``ω₁``) — and ``R = 1/k_s`` with
    the series stiffness ``k_s`` of the whole string: a top torque ``u``
    costs the elastic energy it would store in the string.  Every term is an
    energy, so the weights scale with the string and need no tuning per n
    (Bryson's rule with the string's own energy scales; cf. Franklin, Powell
    & Workman, *Digital Control of Dynamic Systems*, 3rd ed., §9.3).

    Returns
    -------
    Q : ndarray, shape (m + q, m + q)
    R : float
    """
    from stickslip.model.geometry import first_elastic_frequency

    s = plant.string
    J, k = np.asarray(s.J, dtype=float), np.asarray(s.k, dtype=float)
    w1 = first_elastic_frequency(J, k)
    k_s = float(1.0 / np.sum(1.0 / k))
    diag = np.concatenate([J, k, np.full(internal_model.q, float(np.sum(J)) * w1**2)])
    return np.diag(diag), 1.0 / k_s


def design_lqr(plant: Plant, internal_model: InternalModel, Q, R) -> TrackingGains:
    """LQR gains of the augmented plant (7) with weights (11).

    Minimises ``∫ (x̄ᵀ Q x̄ + R u²) dt`` for ``x̄̇ = Ā x̄ + B̄ u`` with
    :func:`control.lqr`; returns ``K_S = K̄[:m]`` and ``K_R = −K̄[m:]``.

    Parameters
    ----------
    plant : Plant
        Drillstring model (5).
    internal_model : InternalModel
        Internal model (6).
    Q : sequence of float or 2-D array
        State weight: a diagonal of m + q entries (the paper's
        ``[1, 1, 1, 10, 1, 1, 1, 1000]``) or a full symmetric PSD matrix
        [units of 1/state²].
    R : float
        Input weight, > 0 [1/(N·m)²].

    Returns
    -------
    TrackingGains

    Raises
    ------
    StickslipInputError
        Wrong size / non-symmetric / indefinite ``Q``, ``R <= 0``, a pair
        (Ā, B̄) that is not stabilisable, or weights that leave a marginal
        mode unpenalised (no stabilising solution).
    """
    size = plant.m + internal_model.q
    Qm = weight_matrix(Q, size, "lqr.Q")
    try:
        Rm = np.asarray(R, dtype=float)
    except (TypeError, ValueError):
        raise fail("lqr.R", "must be a number > 0", R) from None
    if Rm.size != 1 or not np.isfinite(Rm).all() or float(Rm.ravel()[0]) <= 0:
        raise fail("lqr.R", "must be a single finite number > 0 (one input: the top torque)", R)
    r = float(Rm.ravel()[0])
    modes = _augmented_modes(plant, internal_model)
    check_stabilisable(plant, internal_model, modes)
    A_bar, B_bar, _ = augmented_plant(plant, internal_model)
    K_bar, X = _lqr_gain(A_bar, B_bar, Qm, r, modes)
    if not _stable(A_bar - np.outer(B_bar, K_bar), X, Qm + r * np.outer(K_bar, K_bar)):
        raise fail(
            "lqr.Q",
            "the weights leave a marginal mode unpenalised: the LQR loop is not asymptotically stable",
            np.diag(Qm).tolist(),
        )
    m = plant.m
    return TrackingGains(K_S=K_bar[:m], K_R=-K_bar[m:], method="lqr", Q=Qm, R=r)


def _lqr_gain(A_bar: np.ndarray, B_bar: np.ndarray, Qm: np.ndarray, r: float,
              modes=None) -> tuple[np.ndarray, np.ndarray | bool | None]:
    """``K̄ = R⁻¹ B̄ᵀ X`` and what proves the loop stable: ``X`` (sign route), True (modal route, ``X̃ > 0``)
    or None (dense route, or not proven).

    Long strings: the modal Kleinman route (:func:`stickslip.control.modal_riccati.care_gain`, from the
    decomposition ``modes``), then the matrix sign function; otherwise, or if both fail,
    :func:`control.lqr`.
    """
    from stickslip.control.riccati import SIGN_MIN_STATES, RiccatiFailure, blas_threads, solve_care_threads

    if A_bar.shape[0] >= SIGN_MIN_STATES:
        if modes is not None:
            from stickslip.control.modal_riccati import care_gain

            try:
                with blas_threads():
                    sol = care_gain(A_bar, B_bar, Qm, r, modes)
                return sol.K, (True if sol.proven_stable else None)
            except (RiccatiFailure, np.linalg.LinAlgError):
                pass  # the sign route below
        try:
            X = solve_care_threads(A_bar, B_bar[:, None], Qm, np.array([[r]]))
            return (B_bar @ X) / r, X
        except RiccatiFailure:
            pass  # the dense route below decides (and explains a failure)
    import control  # slow to import (scipy.signal, matplotlib): only when a design is asked for

    try:
        K, _, _ = control.lqr(A_bar, B_bar[:, None], Qm, np.array([[r]]))
    except Exception as exc:  # python-control/scipy refuse a pair without stabilising solution
        raise fail("lqr.Q", f"no stabilising Riccati solution ({type(exc).__name__}: {exc})", np.diag(Qm).tolist()) from None
    return np.asarray(K, dtype=float).ravel(), None


def _stable(A_cl: np.ndarray, X: np.ndarray | bool | None = None, Q_cl: np.ndarray | None = None) -> bool:
    """Whether every eigenvalue of ``A_cl`` has a negative real part.

    With the Riccati solution ``X`` the closed loop satisfies the Lyapunov
    equation ``A_clᵀ X + X A_cl = −Q_cl`` (``Q_cl = Q + K̄ᵀ R K̄``); when ``X``
    and ``Q_cl`` are both positive definite (Cholesky succeeds) that proves
    stability (Lyapunov's theorem) at ``O(k³/3)`` instead of an eigenvalue
    computation.  Otherwise the eigenvalues decide.
    """
    if X is not None and Q_cl is not None:
        try:
            if X is not True:  # True: the modal route showed X > 0 (Cholesky of Vᴴ X V)
                np.linalg.cholesky(X)
            np.linalg.cholesky(0.5 * (Q_cl + Q_cl.T))
            return True
        except np.linalg.LinAlgError:
            pass
    return bool(np.max(np.linalg.eigvals(A_cl).real) < 0)
