r"""An independent solution of the off-bottom model of Aarsnes & Shor (2018), by their own numerical method.

Aarsnes & Shor, "Torsional vibrations with bit off bottom", J. Petrol. Sci. Eng. 163: 712-721, solve the
torsional wave equation (their eqs. 1-2) with distributed Coulomb friction (eq. 4, a set-valued law with a
static plateau below ``o_thres``) in Riemann invariants (eq. 11)::

    α = ω + c f,   β = ω − c f,   f = τ / (J G) (twist per metre),   c = sqrt(G / ρ)
    ∂α/∂t + c ∂α/∂x = −S,   ∂β/∂t − c ∂β/∂x = −S,   S = d ω + F / (ρ J)        (eqs. 12-14)

by first-order upwind steps at the CFL limit (eqs. 20-24): ``F̃`` is the friction per metre that brings a
cell to rest within the step; below the threshold speed the cell feels ``clip(F̃, ±F_c)``, above it
``clip(F̃, ±f_rat F_c)``.  Sections meet with continuity of speed and torque (eqs. 16-17, impedance
``Z = J sqrt(G ρ)``), the top cell turns with the top drive (``I ω̇ = τ_m − τ_0``, eq. 10), the bit end is
free (off bottom).  ``F_c = μ_s ρ g A r sin θ`` per metre (eq. 6).

This is a different method from the contact engine (explicit characteristics with a one-step friction
inclusion per cell, against implicit node-lumped time stepping with an exact set-valued solve); used in
``test_offbottom.py`` as the reference for what the published model does.  Only numpy; written from the
paper's equations.
"""

from __future__ import annotations

import math

import numpy as np


def upwind_offbottom(sections, inclination, friction: dict, top_drive: dict, damping_rate, duration: float,
                     cell: float = 10.0, g: float = 9.80665, cfl: float = 0.99) -> dict:
    """Simulate an off-bottom start-up by the upwind scheme of Aarsnes & Shor (2018, sec. 3).

    Parameters
    ----------
    sections : list of dict
        Top to bottom: ``L`` [m], ``od``, ``id`` [m], ``G`` [Pa], ``rho`` [kg/m³].
    inclination : callable
        Inclination [rad] at measured depth [m] (vectorised).
    friction : dict
        ``mu_s`` static friction factor [-], ``f_rat`` kinetic/static ratio [-], ``o_thres`` threshold speed
        [rad/s].
    top_drive : dict
        ``inertia`` [kg·m²], PI gains ``kp`` [N·m·s/rad] and ``ki`` [N·m/rad] on ``ω_sp − ω_TD``, and
        ``setpoint``, a callable giving the speed set-point [rad/s] at time t [s].
    damping_rate : sequence of float
        Distributed damping ``d`` [1/s] per section (torque ``d ρ J ω`` per metre).
    duration, cell : float
        Simulated time [s] and largest cell length [m].
    g, cfl : float
        Gravity [m/s²] and Courant number of the fastest section.

    Returns
    -------
    dict
        ``t`` [s], ``torque`` (motor torque [N·m]) and ``omega_bit`` [rad/s], one sample per step.
    """
    mu_s, f_rat, o_thres = friction["mu_s"], friction["f_rat"], friction["o_thres"]
    kp, ki, setpoint = top_drive["kp"], top_drive["ki"], top_drive["setpoint"]
    c = [math.sqrt(s["G"] / s["rho"]) for s in sections]
    n = [max(1, math.ceil(s["L"] / cell)) for s in sections]
    dx = [s["L"] / k for s, k in zip(sections, n)]
    dt = cfl * min(d / cs for d, cs in zip(dx, c))
    secs = []
    top = 0.0
    for s, k, h, cs, rate in zip(sections, n, dx, c, damping_rate):
        A = math.pi / 4 * (s["od"] ** 2 - s["id"] ** 2)
        J = math.pi / 32 * (s["od"] ** 4 - s["id"] ** 4)
        x = top + (np.arange(k) + 0.5) * h
        secs.append({"a": np.zeros(k), "b": np.zeros(k), "nu": cs * dt / h, "rhoJ": s["rho"] * J, "d": rate,
                     "Fc": mu_s * s["rho"] * g * A * s["od"] / 2 * np.sin(inclination(x)),
                     "Z": J * math.sqrt(s["G"] * s["rho"])})
        top += s["L"]
    steps = int(round(duration / dt))
    t = np.arange(steps) * dt
    torque = np.zeros(steps)
    omega_bit = np.zeros(steps)
    w_td, integral = 0.0, 0.0
    for m in range(steps):
        e = setpoint(t[m]) - w_td
        tau_m = kp * e + ki * integral
        integral += dt * e
        torque[m] = tau_m
        omega_bit[m] = 0.5 * (secs[-1]["a"][-1] + secs[-1]["b"][-1])
        # boundary values: top turns with the top drive, interfaces (eqs. 16-17), free bit (τ = 0)
        ghost_a = [2.0 * w_td - secs[0]["b"][0]]
        ghost_b = []
        for up, low in zip(secs[:-1], secs[1:]):
            zb = low["Z"] / up["Z"]
            b_up = (up["a"][-1] * (1 - zb) + 2 * zb * low["b"][0]) / (1 + zb)
            ghost_b.append(b_up)
            ghost_a.append(up["a"][-1] + b_up - low["b"][0])
        ghost_b.append(secs[-1]["a"][-1])
        for s, ga, gb in zip(secs, ghost_a, ghost_b):
            a, b, nu = s["a"], s["b"], s["nu"]
            da = a - np.concatenate(([ga], a[:-1]))
            db = np.concatenate((b[1:], [gb])) - b
            w = 0.5 * (a + b)
            # friction per metre that stops the cell within the step (eqs. 20-21), limited (eq. 22)
            f_stop = s["rhoJ"] * ((w - 0.5 * nu * (da - db)) / dt - s["d"] * w)
            cap = np.where(np.abs(w) <= o_thres, s["Fc"], f_rat * s["Fc"])
            src = s["d"] * w + np.clip(f_stop, -cap, cap) / s["rhoJ"]
            s["a"] = a - nu * da - dt * src
            s["b"] = b + nu * db - dt * src
        tau_0 = secs[0]["Z"] * 0.5 * (secs[0]["a"][0] - secs[0]["b"][0])
        w_td += dt / top_drive["inertia"] * (tau_m - tau_0)
    return {"t": t, "torque": torque, "omega_bit": omega_bit, "dt": dt}
