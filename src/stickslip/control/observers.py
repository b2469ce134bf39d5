"""State observers that reconstruct the drillstring state from the top-drive speed.

Three kinds share one form, so a controller integrates any of them the same way::

    x̂̇ = A_o x̂ + B_o u + L (y − C_o x̂),     y = ω_r [rad/s],  u = T_r [N·m]

``"place"``
    The paper's observer (9): ``A_o = A``, gain by pole placement
    (:func:`control.place` on the dual pair).  It ignores the bit torque, so
    its estimate is biased whenever ``T_b ≠ 0`` (ERRATA item 9).
``"kalman"``
    Same model, gain of the stationary Kalman–Bucy filter (:func:`control.lqe`).
``"augmented"``
    Disturbance observer on ``[x; T_b]`` with the constant-disturbance model
    ``Ṫ_b = 0``: ``A_o = [[A, B1], [0, 0]]``.  It estimates the bit torque and
    removes the bias in steady slip.

Observability of the augmented pair with ``y = ω_r`` only
----------------------------------------------------------
``([[A, B1], [0, 0]], [C, 0])`` is observable iff ``(A, C)`` is observable and
the PBH matrix at λ = 0, ``[[A, B1], [C, 0]]``, is nonsingular, i.e. the
transfer function ``T_b → ω_r`` has no zero at s = 0.  For the chain it does
not: with local damping, a constant bit torque changes the steady top speed
by ``−1 / Σ d_i`` [rad/(N·m·s)] (−1/475 for Table 1); without local damping
the bit torque changes the total angular momentum ``Σ J_i ω_i``, which the
rigid-body mode carries up to the top.  So ``[x; T_b]`` is observable for any
chain with positive stiffnesses — but only weakly: the bit torque reaches the
top speed through the whole string, and the Krylov matrix of the Table-1
plant has a singular-value ratio of about 1e-5 (8 states).  The check below
is therefore a PBH test (see :func:`stickslip.control.lqr.unreachable_modes`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


import numpy as np

from stickslip.control.lqr import unreachable_modes, weight_matrix
from stickslip.errors import fail
from stickslip.model.statespace import Plant


@dataclass(frozen=True)
class Observer:
    """A linear observer ``x̂̇ = A_o x̂ + B_o u + L (y − C_o x̂)``.

    Attributes
    ----------
    kind : str
        ``"place"``, ``"kalman"`` or ``"augmented"``.
    A_o : ndarray, shape (k, k)
        Model dynamics [1/s].
    B_o : ndarray, shape (k,)
        Top-torque input [1/(kg·m²)].
    C_o : ndarray, shape (k,)
        Output row (the top-drive speed).
    L : ndarray, shape (k,)
        Output-injection gain [units of state per rad/s · 1/s].
    n_states : int
        k: m for the plant observers, m + 1 with the bit-torque estimate.
    bit_speed_row : ndarray, shape (k,)
        ``bit_speed_row @ x̂`` is the estimated bit speed [rad/s].
    bit_torque_row : ndarray, shape (k,) or None
        ``bit_torque_row @ x̂`` is the estimated bit torque [N·m], when estimated.
    settings : dict
        How the gain was obtained (poles or noise intensities), SI units.
    """

    kind: str
    A_o: np.ndarray
    B_o: np.ndarray
    C_o: np.ndarray
    L: np.ndarray
    n_states: int
    bit_speed_row: np.ndarray
    bit_torque_row: np.ndarray | None = None
    settings: dict[str, object] = field(default_factory=dict)

    def error_matrix(self) -> np.ndarray:
        """Estimation-error dynamics ``A_o − L C_o`` [1/s]."""
        return self.A_o - np.outer(self.L, self.C_o)

    def poles(self) -> np.ndarray:
        """Eigenvalues of ``A_o − L C_o`` [1/s]."""
        return np.linalg.eigvals(self.error_matrix())

    def describe(self) -> dict[str, object]:
        """Kind, gain and settings, for summaries."""
        return {"kind": self.kind, "L": self.L.tolist(), "n_states": self.n_states, **self.settings}


def _pole_list(poles, count: int, field: str) -> np.ndarray:
    try:
        p = np.asarray(poles, dtype=complex).ravel()
    except (TypeError, ValueError):
        raise fail(field, "must be a list of (complex) numbers [1/s]", poles) from None
    if p.size != count:
        raise fail(field, f"needs {count} poles, one per observer state", p.size)
    if not np.all(np.isfinite(p)):
        raise fail(field, "must be finite", p.tolist())
    if np.any(p.real >= 0):
        raise fail(field, "observer poles must have negative real parts", [str(z) for z in p])
    key = lambda z: (round(z.real, 12), round(z.imag, 12))  # noqa: E731
    if sorted(map(key, p)) != sorted(map(key, np.conj(p))):
        raise fail(field, "complex poles must come in conjugate pairs", [str(z) for z in p])
    return p


def _check_observable(A: np.ndarray, C: np.ndarray, field: str, only_unstable: bool = False) -> None:
    bad = unreachable_modes(A.T, C[:, None], only_unstable=only_unstable, eigenvalues=_known_eigenvalues(A))
    if bad:
        modes = [f"{z.real:.6g}{z.imag:+.6g}j" for z in bad]
        what = "detectable" if only_unstable else "observable"
        raise fail(field, f"pair (A, C) is not {what} from the top-drive speed; modes it cannot see", modes)


def _known_eigenvalues(A: np.ndarray) -> np.ndarray | None:
    """Eigenvalues of a long string's ``A`` from its modal decomposition (cached: the Kalman design and
    the LQR design reuse it), else None."""
    from stickslip.control import modal_riccati
    from stickslip.control.lqr import KRYLOV_MAX_STATES
    from stickslip.control.riccati import SIGN_MIN_STATES, RiccatiFailure

    if A.shape[0] < max(SIGN_MIN_STATES, KRYLOV_MAX_STATES):
        return None
    try:
        return modal_riccati.modes_of(A).lam
    except (RiccatiFailure, np.linalg.LinAlgError):
        return None


def _place_gain(A: np.ndarray, C: np.ndarray, poles: np.ndarray, field: str) -> np.ndarray:
    _check_observable(A, C, "observer.plant")
    # scipy's Tits–Yang placement, exactly as control.place calls it, without python-control's own import
    from scipy.signal import place_poles

    try:
        K = place_poles(np.array(A.T, dtype=float, ndmin=2), np.array(C[:, None], dtype=float, ndmin=2),
                        np.atleast_1d(np.squeeze(np.asarray(poles))), method="YT").gain_matrix
    except ValueError as exc:  # e.g. a pole repeated more often than there are outputs
        raise fail(field, f"pole placement failed: {exc}", [str(z) for z in poles]) from None
    return np.asarray(K, dtype=float).ravel()


def _noise_model(process_noise, noise_input: str, G_torque: np.ndarray, k: int, field: str):
    """Noise input matrix G and intensity W of the process noise."""
    if noise_input == "torque":
        return G_torque, weight_matrix(process_noise, 2, field)
    if noise_input == "state":
        return np.eye(k), weight_matrix(process_noise, k, field)
    raise fail("observer.noise_input", "must be 'torque' or 'state'", noise_input)


def _measurement_noise(value) -> float:
    try:
        v = float(np.asarray(value, dtype=float).ravel()[0]) if np.size(value) == 1 else None
    except (TypeError, ValueError):
        v = None
    if v is None or not np.isfinite(v) or v <= 0:
        raise fail("observer.measurement_noise", "must be one number > 0 [(rad/s)²·s]", value)
    return v


def _lqe_gain(A, G, C, W, V) -> np.ndarray:
    """Kalman gain ``L = P Cᵀ V⁻¹`` of the filter CARE (the dual of the LQR one).

    Long strings: the modal Kleinman route (:func:`stickslip.control.modal_riccati.care_gain` on
    ``(Aᵀ, Cᵀ, G W Gᵀ, V)`` with the decomposition of ``A``, shared with the LQR design), then
    :func:`stickslip.control.riccati.solve_care`; otherwise (or if both fail) :func:`control.lqe`.
    """
    from stickslip.control import modal_riccati
    from stickslip.control.riccati import SIGN_MIN_STATES, RiccatiFailure, blas_threads, solve_care_threads

    if A.shape[0] >= SIGN_MIN_STATES:
        try:
            with blas_threads():
                modes = modal_riccati.modes_of(A).transposed()
                return modal_riccati.care_gain(A.T, C, (G, W), V, modes, prove_stable=False).K
        except (RiccatiFailure, np.linalg.LinAlgError):
            pass  # the sign route below
        try:
            P = solve_care_threads(A.T, C[:, None], G @ W @ G.T, np.array([[V]]))
            return (P @ C) / V
        except RiccatiFailure:
            pass  # the dense route below decides (and explains a failure)
    import control  # slow to import (scipy.signal, matplotlib): only when a design is asked for

    try:
        L, _, _ = control.lqe(A, G, C[None, :], W, np.array([[V]]))
    except Exception as exc:  # no stabilising filter Riccati solution
        raise fail("observer.process_noise", f"no stabilising filter Riccati solution ({type(exc).__name__}: {exc})", np.diag(W).tolist()) from None
    return np.asarray(L, dtype=float).ravel()


def _bit_row(k: int, index: int) -> np.ndarray:
    row = np.zeros(k)
    row[index] = 1.0
    return row


def _plant_observer(plant: Plant, kind: str, L: np.ndarray, settings: dict) -> Observer:
    """An observer on the plant's own state (5), gain ``L``."""
    return Observer(
        kind=kind,
        A_o=plant.A.copy(),
        B_o=plant.B.copy(),
        C_o=plant.C.copy(),
        L=L,
        n_states=plant.m,
        bit_speed_row=_bit_row(plant.m, plant.bit),
        settings=settings,
    )


#: Damping ratio given to the observer's poles by :func:`default_observer_poles` [-].
DEFAULT_OBSERVER_ZETA = 0.7


def default_observer_poles(A: np.ndarray, zeta: float = DEFAULT_OBSERVER_ZETA, floor: float | None = None) -> np.ndarray:
    """Observer poles derived from the model's own modes, for any n.

    Each oscillatory eigenvalue ``λ = ω(−ζ ± j√(1−ζ²))`` of ``A`` keeps its
    natural frequency ``ω`` and gets at least the damping ratio ``zeta``
    (``ω(−zeta ± j√(1−zeta²))``); a real eigenvalue (the rigid-body mode,
    over-damped modes) is moved to at most ``−floor`` (default: the first
    modal frequency).  A classic "add damping, keep the bandwidth" choice: the
    estimation error decays within about one period of each mode and the gain
    stays moderate (no pole faster than the model's own fastest mode).
    Coinciding poles are spread by 0.1 % so that the placement is well posed.

    Parameters
    ----------
    A : ndarray, shape (m, m)
        System matrix.
    zeta : float
        Minimum damping ratio of the observer poles [-].
    floor : float, optional
        Minimum decay rate of the real poles [1/s].

    Returns
    -------
    ndarray of complex, shape (m,)
    """
    lam = np.linalg.eigvals(np.asarray(A, dtype=float))
    osc = lam[np.abs(lam.imag) > 1e-9 * np.maximum(np.abs(lam), 1e-300)]
    w_first = float(np.min(np.abs(osc))) if osc.size else 1.0
    floor = w_first if floor is None else float(floor)
    out = []
    for z in lam:
        w = abs(z)
        if abs(z.imag) > 1e-9 * max(w, 1e-300):
            if -z.real < zeta * w:
                z = w * complex(-zeta, math.copysign(math.sqrt(1.0 - zeta**2), z.imag))
        else:
            z = complex(min(z.real, -floor), 0.0)
        out.append(z)
    out = np.array(out)
    order = np.argsort(out.real)
    seen: list[complex] = []
    for i in order:
        z = out[i]
        while any(abs(z - v) < 1e-3 * max(abs(z), 1e-9) for v in seen):
            z = complex(z.real * 1.001, z.imag * 1.001)
        out[i] = z
        seen.append(z)
    # conjugate pairs stay exact conjugates (the spreading acts on both alike)
    return out


def default_noise(plant: Plant) -> tuple[list[float], float]:
    """Default Kalman intensities ``([W_r, W_b], V)`` derived from the string, for any n.

    Torque scale ``T* = sqrt(J_tot k_s)·(1 rad/s)`` (the string's impedance
    times a unit speed) and time scale ``τ₁ = 2π/ω₁`` (first elastic mode):
    white top-torque error ``W_r = 1e-2 T*² τ₁`` [(N·m)²·s], bit-torque
    random walk ``W_b = 10 T*²/τ₁`` [(N·m)²/s] (it may change by about
    ``T*`` within a third of a period) and speed noise ``V = (0.01 rad/s)² τ₁``
    [(rad/s)²·s].
    """
    from stickslip.model.geometry import first_elastic_frequency

    s = plant.string
    J, k = np.asarray(s.J, dtype=float), np.asarray(s.k, dtype=float)
    tau = 2.0 * math.pi / first_elastic_frequency(J, k)
    t_star2 = float(np.sum(J)) * float(1.0 / np.sum(1.0 / k))
    return [1e-2 * t_star2 * tau, 10.0 * t_star2 / tau], 1e-4 * tau


def place_observer(plant: Plant, poles) -> Observer:
    """The paper's observer (9) with poles placed at ``poles`` (eq. 13 → eq. 14).

    Parameters
    ----------
    plant : Plant
        Drillstring model (5).
    poles : sequence of complex
        m eigenvalues of ``A − L C`` [1/s], negative real parts, conjugate pairs.

    Returns
    -------
    Observer
        ``kind = "place"``, ``L`` of shape (m,).

    Raises
    ------
    StickslipInputError
        Wrong pole count, unstable or unpaired poles, (A, C) not observable,
        or a placement :func:`control.place` cannot do (repeated poles).
    """
    m = plant.m
    p = _pole_list(poles, m, "observer.poles")
    L = _place_gain(plant.A, plant.C, p, "observer.poles")
    return _plant_observer(plant, "place", L, {"poles": [[float(z.real), float(z.imag)] for z in p]})


def kalman_observer(plant: Plant, process_noise, measurement_noise, noise_input: str = "torque") -> Observer:
    """Stationary Kalman–Bucy filter for the plant (5), gain by :func:`control.lqe`.

    Noise model::

        ẋ = A x + B u + B1 T_b + G w,    y = C x + v,
        E[w(t) w(τ)ᵀ] = W δ(t − τ),      E[v(t) v(τ)] = V δ(t − τ).

    With ``noise_input="torque"`` the process noise is torque noise
    ``w = [w_r, w_b]`` entering through ``G = [B, B1]`` (unknown top-torque
    error and bit-torque fluctuation); with ``"state"``, ``G = I`` (noise on
    every state, a modelling-error allowance).

    Parameters
    ----------
    plant : Plant
        Drillstring model (5).
    process_noise : float, sequence or 2-D array
        ``"torque"``: intensities ``[W_r, W_b]`` [(N·m)²·s] (a scalar is used for
        both); ``"state"``: scalar, m diagonal entries or an m × m PSD matrix
        [state unit² · s].
    measurement_noise : float
        Intensity ``V`` of the top-speed measurement noise, > 0 [(rad/s)²·s].
    noise_input : {"torque", "state"}
        Where the process noise enters.

    Returns
    -------
    Observer
        ``kind = "kalman"``.

    Raises
    ------
    StickslipInputError
        Bad intensities or a pair (A, C) that is not detectable.
    """
    m = plant.m
    G, W = _noise_model(process_noise, noise_input, np.column_stack([plant.B, plant.B1]), m, "observer.process_noise")
    V = _measurement_noise(measurement_noise)
    _check_observable(plant.A, plant.C, "observer.plant", only_unstable=True)
    L = _lqe_gain(plant.A, G, plant.C, W, V)
    return _plant_observer(
        plant, "kalman", L, {"noise_input": noise_input, "process_noise": W.tolist(), "measurement_noise": V}
    )


def augmented_matrices(plant: Plant) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Model of ``[x; T_b]`` with ``Ṫ_b = 0``: ``([[A, B1], [0, 0]], [B; 0], [C, 0])``."""
    m = plant.m
    A_e = np.zeros((m + 1, m + 1))
    A_e[:m, :m] = plant.A
    A_e[:m, m] = plant.B1
    B_e = np.concatenate([plant.B, [0.0]])
    C_e = np.concatenate([plant.C, [0.0]])
    return A_e, B_e, C_e


def augmented_observer(
    plant: Plant,
    poles=None,
    process_noise=None,
    measurement_noise=None,
    noise_input: str = "torque",
) -> Observer:
    """Disturbance observer of ``[x; T_b]`` (constant bit-torque model ``Ṫ_b = 0``).

    Give either ``poles`` (m + 1 of them, :func:`control.place`) or both noise
    intensities (:func:`control.lqe`).  In the Kalman form the bit torque is a
    random walk ``Ṫ_b = w_b``.

    Parameters
    ----------
    plant : Plant
        Drillstring model (5).
    poles : sequence of complex, optional
        m + 1 eigenvalues of ``A_o − L C_o`` [1/s].
    process_noise : float, sequence or 2-D array, optional
        ``"torque"``: ``[W_r, W_b]`` — white top-torque noise [(N·m)²·s] and
        the random-walk intensity of the bit torque [(N·m)²/s] (a scalar is
        used for both); ``"state"``: scalar, m + 1 diagonal entries or a PSD
        matrix on ``[x; T_b]``.
    measurement_noise : float, optional
        Top-speed measurement noise intensity, > 0 [(rad/s)²·s].
    noise_input : {"torque", "state"}
        Where the process noise enters.

    Returns
    -------
    Observer
        ``kind = "augmented"``, ``n_states = m + 1``, ``bit_torque_row`` set.

    Raises
    ------
    StickslipInputError
        Neither poles nor noise given, bad poles/intensities, or an augmented
        pair that is not observable (not detectable for the Kalman gain).
    """
    m = plant.m
    A_e, B_e, C_e = augmented_matrices(plant)
    if poles is not None:
        p = _pole_list(poles, m + 1, "observer.poles")
        L = _place_gain(A_e, C_e, p, "observer.poles")
        settings: dict[str, object] = {"poles": [[float(z.real), float(z.imag)] for z in p]}
    elif process_noise is not None and measurement_noise is not None:
        G_t = np.zeros((m + 1, 2))
        G_t[:m, 0] = plant.B
        G_t[m, 1] = 1.0
        G, W = _noise_model(process_noise, noise_input, G_t, m + 1, "observer.process_noise")
        V = _measurement_noise(measurement_noise)
        _check_observable(A_e, C_e, "observer.plant", only_unstable=True)
        L = _lqe_gain(A_e, G, C_e, W, V)
        settings = {"noise_input": noise_input, "process_noise": W.tolist(), "measurement_noise": V}
    else:
        raise fail("observer.poles", "give poles, or both process_noise and measurement_noise", poles)
    return Observer(
        kind="augmented",
        A_o=A_e,
        B_o=B_e,
        C_o=C_e,
        L=L,
        n_states=m + 1,
        bit_speed_row=_bit_row(m + 1, plant.bit),
        bit_torque_row=_bit_row(m + 1, m),
        settings=settings,
    )
