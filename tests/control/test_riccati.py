"""The sign-function CARE solver of long strings against the dense generalised-Schur route.

The independent reference is scipy's ``solve_continuous_are`` (the route
:func:`control.lqr` / :func:`control.lqe` take, and the library's route below
:data:`SIGN_MIN_STATES` states).  Tolerance of the gains: relative 1e-9.  Both
methods are backward stable; for these problems (condition numbers of the CARE
below ~1e3) their solutions agree to ~1e-12 relative (measured 1e-13 on the
paper string, 4e-12 on n = 128), so 1e-9 leaves room for BLAS and thread
differences and still catches any wrong block, sign or transpose (those give
O(1) errors).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from stickslip.control import InternalModel, augmented_plant, design_lqr, kalman_observer
from stickslip.control.riccati import (
    RESIDUAL_MAX, SIGN_MIN_STATES, THREADS_ENV, RiccatiFailure, care_residual, design_threads, matrix_sign,
    lyapunov_sign, newton_refine, solve_care,
)
from stickslip.model import GeometryDamping, Section, build_string, plant, preset

GAIN_RTOL = 1e-9

#: A 30-element geometry string: drill pipe, heavy-weight pipe and BHA, mud drag and link damping.
GEOMETRY_30 = [
    Section("dp", 2500.0, 0.127, 0.1086, 79.3e9, 7850.0, 20),
    Section("hwdp", 250.0, 0.127, 0.0762, 79.3e9, 7850.0, 6),
    Section("bha", 180.0, 0.1715, 0.0714, 79.3e9, 7850.0, 4),
]
DAMPING_30 = GeometryDamping(local_per_length=0.05, mutual_ratio=0.05, top_drive=425.0, bit=50.0)


def _strings():
    return {
        "paper": plant(preset("paper")),
        "geometry-30": plant(build_string(GEOMETRY_30, 930.0, 50.0, DAMPING_30)),
    }


def _lqr_problem(p):
    A, B, _ = augmented_plant(p, InternalModel.step())
    Q = np.ones(p.m + 1)
    Q[p.bit] = 10.0
    Q[-1] = 1000.0
    return A, B[:, None], np.diag(Q), np.array([[1e-3]])


def _kalman_problem(p):
    G = np.column_stack([p.B, p.B1])
    return p.A.T, p.C[:, None], G @ np.diag([1e6, 1e6]) @ G.T, np.array([[1e-4]])


def _rel(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


@pytest.mark.parametrize("name", ["paper", "geometry-30"])
@pytest.mark.parametrize("problem", [_lqr_problem, _kalman_problem], ids=["lqr", "kalman"])
def test_sign_route_equals_the_dense_route(name, problem):
    p = _strings()[name]
    A, B, Q, R = problem(p)
    X = solve_care(A, B, Q, R)
    X_ref = scipy.linalg.solve_continuous_are(A, B, Q, R)
    gain, gain_ref = np.linalg.solve(R, B.T @ X), np.linalg.solve(R, B.T @ X_ref)
    assert _rel(gain, gain_ref) < GAIN_RTOL
    assert _rel(X, X_ref) < GAIN_RTOL
    assert np.allclose(X, X.T, rtol=0, atol=0)
    # stabilising: the closed loop A − G X has every eigenvalue in the open left half-plane
    assert np.max(np.linalg.eigvals(A - B @ gain).real) < 0


def test_long_string_designs_match_python_control():
    # since the modal Kleinman route these designs take it (asserted in test_modal_riccati.py); the sign
    # route is checked directly by the solve_care tests here
    import control

    p = plant(preset("paper", n_pipe=62))  # n = 65: 129 states, 130 with the internal model
    assert p.m >= SIGN_MIN_STATES
    A, B, Q, R = _lqr_problem(p)
    gains = design_lqr(p, InternalModel.step(), np.diag(Q), float(R[0, 0]))
    K_ref, _, _ = control.lqr(A, B, Q, R)
    np.testing.assert_allclose(gains.K_bar, np.ravel(K_ref), rtol=GAIN_RTOL, atol=0)
    obs = kalman_observer(p, [1e6, 1e6], 1e-4)
    L_ref, _, _ = control.lqe(p.A, np.column_stack([p.B, p.B1]), p.C[None, :], np.diag([1e6, 1e6]),
                              np.array([[1e-4]]))
    np.testing.assert_allclose(obs.L, np.ravel(L_ref), rtol=0, atol=GAIN_RTOL * np.max(np.abs(L_ref)))


def test_matrix_sign_of_a_diagonalisable_matrix():
    rng = np.random.default_rng(7)
    V = rng.standard_normal((12, 12)) + 3 * np.eye(12)
    lam = np.concatenate([-np.logspace(-2, 3, 6), np.logspace(-1, 2, 6)])
    M = V @ np.diag(lam) @ np.linalg.inv(V)
    S = matrix_sign(M)
    np.testing.assert_allclose(S, V @ np.diag(np.sign(lam)) @ np.linalg.inv(V), atol=1e-8)
    np.testing.assert_allclose(S @ S, np.eye(12), atol=1e-8)


def test_imaginary_axis_eigenvalues_are_refused():
    # an undamped oscillator that the weight does not see: the Hamiltonian keeps ±1j, no stabilising solution
    A = np.array([[0.0, 1.0], [-1.0, 0.0]])
    with pytest.raises(RiccatiFailure):
        solve_care(A, np.array([[0.0], [1.0]]), np.zeros((2, 2)), np.array([[1.0]]))


def test_residual_is_relative_and_zero_at_the_solution():
    A, B, Q, R = _lqr_problem(plant(preset("paper")))
    X = scipy.linalg.solve_continuous_are(A, B, Q, R)
    G = B @ np.linalg.solve(R, B.T)
    assert care_residual(A, G, Q, X) < 1e-12
    assert care_residual(A, G, Q, 1.01 * X) > 1e-4


def test_design_threads(monkeypatch):
    monkeypatch.setenv(THREADS_ENV, "3")
    assert design_threads() == 3
    monkeypatch.delenv(THREADS_ENV)
    import os

    assert 1 <= design_threads() <= (os.cpu_count() or 1)


@pytest.mark.parametrize("problem", [_lqr_problem, _kalman_problem], ids=["lqr", "kalman"])
def test_newton_refinement_restores_a_perturbed_solution(problem):
    # a solution off by 1e-8 of its largest entry (residual 2e-5 / 3e-4; the n = 1 024 sign solution: 2e-6)
    # is brought back to the dense route's: Newton converges quadratically, two steps reach round-off
    p = _strings()["geometry-30"]
    A, B, Q, R = problem(p)
    G = B @ np.linalg.solve(R, B.T)
    X_ref = scipy.linalg.solve_continuous_are(A, B, Q, R)
    E = np.random.default_rng(3).standard_normal(X_ref.shape)
    X0 = X_ref + 1e-8 * np.max(np.abs(X_ref)) * (E + E.T) / 2
    assert care_residual(A, G, Q, X0) > RESIDUAL_MAX
    X, res = newton_refine(A, G, Q, X0)
    assert res < 0.01 * RESIDUAL_MAX
    assert res == care_residual(A, G, Q, X)
    assert _rel(X, X_ref) < GAIN_RTOL
    assert np.array_equal(X, X.T)


def test_solve_care_refines_an_inaccurate_sign_solution(monkeypatch):
    # a sign function perturbed at 1e-7 leaves a residual above RESIDUAL_MAX: the Newton steps
    # bring the solution to the dense route's instead of raising (and falling back to it)
    import stickslip.control.riccati as riccati

    exact = riccati.matrix_sign
    monkeypatch.setattr(riccati, "matrix_sign", lambda H: exact(H) * (1 + 1e-7))
    A, B, Q, R = _kalman_problem(_strings()["geometry-30"])
    G = B @ np.linalg.solve(R, B.T)
    X = solve_care(A, B, Q, R)
    X_ref = scipy.linalg.solve_continuous_are(A, B, Q, R)
    assert care_residual(A, G, Q, X) <= RESIDUAL_MAX
    assert _rel(X, X_ref) < GAIN_RTOL


@pytest.mark.parametrize("problem", [_lqr_problem, _kalman_problem], ids=["lqr", "kalman"])
def test_sign_route_on_a_long_string_equals_the_dense_route(problem):
    # n = 128 elements: 255 states (256 with the internal model), above SIGN_MIN_STATES
    p = plant(preset("paper", n_pipe=125))
    A, B, Q, R = problem(p)
    assert A.shape[0] >= SIGN_MIN_STATES
    X = solve_care(A, B, Q, R)
    X_ref = scipy.linalg.solve_continuous_are(A, B, Q, R)
    G = B @ np.linalg.solve(R, B.T)
    assert care_residual(A, G, Q, X) <= RESIDUAL_MAX
    gain, gain_ref = np.linalg.solve(R, B.T @ X), np.linalg.solve(R, B.T @ X_ref)
    assert _rel(gain, gain_ref) < GAIN_RTOL
    assert _rel(X, X_ref) < GAIN_RTOL


def test_lyapunov_sign_equals_bartels_stewart():
    # the stable closed loop of the geometry string's Kalman filter and a symmetric right-hand side:
    # scipy's Schur-based solver is the independent reference; both backward stable, 1e-9 relative
    A, B, Q, R = _kalman_problem(_strings()["geometry-30"])
    X = scipy.linalg.solve_continuous_are(A, B, Q, R)
    Ac = A - B @ np.linalg.solve(R, B.T @ X)
    E = np.random.default_rng(5).standard_normal(Ac.shape)
    W = E + E.T
    Y = lyapunov_sign(Ac, W)
    Y_ref = scipy.linalg.solve_continuous_lyapunov(Ac.T, -W)
    assert _rel(Y, Y_ref) < GAIN_RTOL
    assert np.array_equal(Y, Y.T)


def test_lyapunov_sign_refuses_an_unstable_matrix():
    with pytest.raises(RiccatiFailure):
        lyapunov_sign(np.diag([-1.0, 2.0]), np.eye(2))
