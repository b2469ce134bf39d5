"""Compiled pieces of the realistic top drive (``[actuator]``, :mod:`stickslip.sim.actuator`) that every
kernel with a sampled controller shares: what the controller sees at a sample instant, and the command it
may send (the Runge–Kutta kernel, :func:`stickslip.sim.rk.closed_loop._update`, and the contact kernel,
:func:`stickslip.sim.contact._sample`, read their own tables and call these).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def delayed_measurement(y, quantum, z, b0, n_delay):  # pragma: no cover - compiled
    """The top speed the controller sees [rad/s]: ``y`` quantised to ``quantum`` (0: not quantised), then
    through the ``n_delay``-sample delay buffer ``z[b0 : b0 + n_delay]`` (shifted in place; oldest first)."""
    if quantum > 0.0:
        y = quantum * np.rint(y / quantum)
    if n_delay > 0:
        oldest = z[b0]
        for j in range(n_delay - 1):
            z[b0 + j] = z[b0 + j + 1]
        z[b0 + n_delay - 1] = y
        y = oldest
    return y


@njit(cache=True, inline="always")
def limited_command(u, prev, rate_step, limit):  # pragma: no cover - compiled
    """The held torque command [N·m]: ``u`` within ``rate_step`` of the previous one ``prev`` (``inf``: no rate
    limit), then within ``±limit``."""
    if rate_step < np.inf:
        u = min(max(u, prev - rate_step), prev + rate_step)
    return min(max(u, -limit), limit)
