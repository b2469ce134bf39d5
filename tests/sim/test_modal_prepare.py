"""The modal engine's diagonalisation (:func:`stickslip.sim.modal.prepare._modal`) in the real form.

Independent reference: numpy's complex eigenvector matrix ``V`` and its complex inverse (the
previous route).  ``W⁻¹`` is the inverse of the real form in real arithmetic; the rows of ``V⁻¹``
read off it must be those of ``inv(V)`` for the representative eigenvalues, the condition number
``‖V‖₁ ‖V⁻¹‖₁`` that of the full complex matrices.  Tolerances: 1e-10 relative — both inverses are
backward stable and the test matrices have eigenvector condition numbers ≤ 1e3, so the two agree to
~1e-13; a wrong column, sign or conjugate gives O(1).
"""

from __future__ import annotations

import numpy as np
import pytest

from stickslip.sim.modal.prepare import THREADED_MIN_STATES, _diagonalised, _modal, _separated_eig

RTOL = 1e-10


def _matrix(N: int, seed: int = 11) -> np.ndarray:
    """A real N × N matrix with real eigenvalues and conjugate pairs (a damped chain's kind of spectrum)."""
    rng = np.random.default_rng(seed)
    n_pairs = N // 3
    n_real = N - 2 * n_pairs
    D = np.zeros((N, N))
    D[range(n_real), range(n_real)] = -rng.uniform(0.1, 50.0, n_real)
    for i in range(n_pairs):
        a, b = -rng.uniform(0.01, 5.0), rng.uniform(1.0, 200.0)
        j = n_real + 2 * i
        D[j : j + 2, j : j + 2] = [[a, b], [-b, a]]
    T = np.eye(N) + 0.3 * rng.standard_normal((N, N)) / np.sqrt(N)
    return T @ D @ np.linalg.inv(T)


@pytest.mark.parametrize("N", [7, 60])
def test_real_form_matches_the_complex_inverse(N):
    M = _matrix(N)
    md = _modal(M, "test")
    w, V = np.linalg.eig(M)
    Vinv = np.linalg.inv(V)
    assert np.allclose(md.W @ md.Winv, np.eye(N), rtol=0, atol=1e-12)
    # each representative eigenvalue: its eigenvector and the matching row of inv(V)
    for k in range(md.nr):
        j = int(np.argmin(np.abs(w - md.lam[k])))
        scale = md.Vr[:, k] @ Vinv[j]  # eig's columns are unique up to a complex factor
        np.testing.assert_allclose(md.Vr[:, k], scale * V[:, j], rtol=0, atol=RTOL * np.abs(V[:, j]).max() * abs(scale))
        np.testing.assert_allclose(md.Vinv_r[k], Vinv[j] / scale, rtol=0, atol=RTOL * np.abs(Vinv[j]).max() / abs(scale))
    cond_ref = np.linalg.norm(V, 1) * np.linalg.norm(Vinv, 1)
    assert md.cond == pytest.approx(cond_ref, rel=RTOL)
    assert md.residual < 1e-12
    # M z = W (real form of Λ) W⁻¹ z on a vector: the modal propagation's contract
    z = np.random.default_rng(2).standard_normal(N)
    xi = md.Vinv_r @ z
    back = np.real((md.Vr * md.weight) @ (md.lam * xi))
    np.testing.assert_allclose(back, M @ z, rtol=0, atol=1e-10 * np.abs(M @ z).max())


def test_large_loops_diagonalise_alike_with_limited_threads():
    N = THREADED_MIN_STATES + 4
    mats = (_matrix(N, 3), _matrix(N, 4))
    limited = _diagonalised(mats)
    for md, M in zip(limited, mats):
        ref = _modal(M, "test")
        np.testing.assert_allclose(np.sort_complex(md.lam), np.sort_complex(ref.lam), rtol=1e-12)
        assert md.cond == pytest.approx(ref.cond, rel=1e-8)


def _observer_loop(n: int):
    """Closed-loop stick and slip matrices of the paper's tracking controller with a Kalman observer (n elements)."""
    from stickslip.control import InternalModel, ObserverTrackingController, design_lqr, kalman_observer
    from stickslip.model import plant, preset
    from stickslip.schedule import Schedule
    from stickslip.sim.modal.prepare import _closed_loop, _loop_of

    p = plant(preset("paper", n_pipe=n - 3))
    Q = np.ones(p.m + 1)
    Q[p.bit], Q[-1] = 10.0, 1000.0
    im = InternalModel.step()
    top = ObserverTrackingController(p, design_lqr(p, im, np.diag(Q), 1e-3),
                                     kalman_observer(p, [1e6, 1e6], 1e-4), im, Schedule.constant(12.0))
    return p, _closed_loop(p, _loop_of(p, top))["A"]


def test_separation_principle_splits_the_slip_loop_only():
    # slip: the observer's model is the plant's, so e = x − x̂ obeys ė = (A − LC) e; stick: the
    # clamped bit makes the plant differ from the observer's model and the loop stays coupled
    p, (stick, slip) = _observer_loop(12)
    assert _separated_eig(slip, p.m) is not None
    assert _separated_eig(stick, p.m) is None
    split, full = _modal(slip, "slip", p.m), _modal(slip, "slip")
    # same spectrum (the union of the LQR loop's and the observer's poles) and eigenvector condition
    np.testing.assert_allclose(np.sort_complex(split.lam), np.sort_complex(full.lam), rtol=1e-12)
    assert split.cond == pytest.approx(full.cond, rel=1e-8)
    assert split.residual < 1e-12
    # the same linear map z -> η -> z on any vector (W W⁻¹ = I; modal coordinates reproduce M z)
    z = np.random.default_rng(9).standard_normal(slip.shape[0])
    np.testing.assert_allclose(split.W @ (split.Winv @ z), z, rtol=0, atol=1e-12 * np.abs(z).max())
    back = np.real((split.Vr * split.weight) @ (split.lam * (split.Vinv_r @ z)))
    np.testing.assert_allclose(back, slip @ z, rtol=0, atol=1e-10 * np.abs(slip @ z).max())
