"""Numbers and names of the modal engine: collocation nodes, limits, step kinds, slots, packs.

The kernels of :mod:`stickslip.sim.modal` read the collocation constants as
module globals (numba freezes them into the compiled code) and exchange their
data as a few named tuples instead of long argument lists:

* :class:`Tables` — one prepared closed loop (modal data, step tables of every
  level, interior-output tables) and its ladder ``(H0, J, a)``;
* :class:`StepTable` — the table of one step (a level's or an irregular one);
* :class:`Run` — the per-run parameters (law, schedules, end, initial state);
* :class:`Record` — what a run writes (modal rows, step records, events, peaks,
  counters, batch metrics);
* :class:`Work` — the run's scratch arrays.

The loop state of a run lives in two small arrays, ``si`` (integers, slots
``I_*``) and ``sf`` (floats, slots ``F_*``), so that the step, transition and
output functions can share it by name.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np

from stickslip.sim.status import Status

# --------------------------------------------------------------------------- collocation

#: Collocation nodes per step (Gauss–Lobatto on [0, 1]).
NU = 5
_GL = np.array([-1.0, -math.sqrt(3.0 / 7.0), 0.0, math.sqrt(3.0 / 7.0), 1.0])
NODES = 0.5 * (1.0 + _GL)
#: Check points (defect and interpolant checks): middle of the first and last node intervals.
CHECKS = np.array([0.5 * NODES[1], 0.5 * (NODES[3] + 1.0)])
#: Evaluation points of a step table: nodes 1..NU-1 (the last is the step end) then the checks.
EVAL_U = np.concatenate([NODES[1:], CHECKS])
N_EVAL = EVAL_U.size
#: Lagrange basis in monomials: l_i(u) = sum_j LMON[i, j] u^j.
LMON = np.ascontiguousarray(np.linalg.inv(np.vander(NODES, NU, increasing=True)).T)
LVAL = np.ascontiguousarray(np.vander(EVAL_U, NU, increasing=True) @ LMON.T)  # LVAL[p, i] = l_i(EVAL_U[p])
FACT = np.array([float(math.factorial(j)) for j in range(NU + 2)])
INVFACT = 1.0 / FACT
#: Hermite interpolation on t = 2u - 1: coefficients = HINV @ [y(t_m), dy/dt(t_m)].
TN = 2.0 * NODES - 1.0
TCHK = 2.0 * CHECKS - 1.0
#: Evaluation point of a step table that is the step's end (node NU - 1).
I_END = NU - 2


def _hermite_inverse() -> np.ndarray:
    deg = 2 * NU
    H = np.zeros((deg, deg))
    for m, tm in enumerate(TN):
        for k in range(deg):
            H[m, k] = tm**k
            H[NU + m, k] = k * tm ** (k - 1) if k > 0 else 0.0
    return np.ascontiguousarray(np.linalg.inv(H))


HINV = _hermite_inverse()

# --------------------------------------------------------------------------- limits

#: Largest step by default [s] (the ladder refines it where the friction needs it).
DEFAULT_H = 1.28
#: Finest step of the ladder [s] (about; a power-of-two fraction of ``h``) on a string whose bit
#: time scale ``sqrt(J_b / k_b)`` is at least :data:`BIT_TIME_SCALE`; shorter in proportion on faster
#: strings (a laboratory rig: 1.5e-3 kg·m² on 1.5 N·m/rad, 0.032 s -> 4.4e-6 s).
FINEST_STEP = 1e-4
#: The paper's bit time scale sqrt(J_b / k_b) = sqrt(471.97 / 907.48) [s] (Table 1).
BIT_TIME_SCALE = 0.7212
#: Default bound on the bit-acceleration defect of the friction polynomial [rad/s²].
DEFAULT_TOL = 1e-6
#: A priori limit of ``τ |∂T_b/∂ω| / J_b`` (nonlinear stiffness per step).
KAPPA_MAX = 0.5
#: Most transitions allowed within one largest step before the run is called chattering.
MAX_EVENTS_PER_STEP = 8
MAX_EVENTS = 100_000
#: First capacity of the event and peak buffers of a recorded run; the step loop pauses and they
#: double whenever fewer than :data:`GROW_MARGIN` slots are left (no rerun).
FIRST_CAPACITY = 256
GROW_MARGIN = 16
#: Largest ratio h / dt_out (interior output points per step + 1).
MAX_INTERIOR = 128
#: Largest acceptable relative residual of the modal decomposition.
MODAL_RESIDUAL_MAX = 1e-9
MODAL_COND_MAX = 1e10
#: Interior output points of long steps are evaluated by matrix products (BLAS) when these
#: matrices fit in this many bytes, else inside the kernel.
BIG_BYTES_MAX = 8 * 2**20
#: ``out_mode`` of a grid row the kernel has not written (an interior point of a recorded step).
UNWRITTEN = 99
#: "Never": a time far beyond any run [s], and its negative.
FAR = 1e300

# --------------------------------------------------------------------------- names

# status codes of the kernels (:class:`~stickslip.sim.status.Status`, as plain ints for numba)
ST_OK = int(Status.OK)
ST_EVENTS_FULL = int(Status.EVENTS_FULL)
ST_PEAKS_FULL = int(Status.PEAKS_FULL)
ST_ACCURACY = int(Status.ACCURACY)
ST_CHATTER = int(Status.CHATTER)
ST_LOOP = int(Status.LOOP)
ST_GROW = int(Status.GROW)

#: Modes (phases) of the bit, as the reference engine's: stuck, slipping forward, slipping backward.
STICK, SLIP_FWD, SLIP_BACK = 0, 1, -1
#: Tables per mode: index 0 the stick closed loop, 1 the slip closed loop.
TAB_STICK, TAB_SLIP = 0, 1

#: Step kinds: an aligned ladder step of level j; a step to the target (event or breakpoint);
#: a step back onto the ladder's grid; a shortened irregular step (after a rejection).
STEP_REGULAR, STEP_TO_TARGET, STEP_TO_TICK, STEP_FREE = 0, 2, 3, 4

#: Integer loop state ``si``: mode, clock tick (finest steps), on the grid, desired level, a located
#: event pending (and its tick), previous friction polynomial valid, next breakpoint, counters
#: (events, peaks, steps, rejected, irregular, zero-length steps, step records, stick events), status,
#: the current step (kind, level, tick it goes to), the target's tick and whether it is the end, and the
#: interior points of the batch metric channels computed (see :mod:`~stickslip.sim.modal.metric_bounds`).
(I_MODE, I_TICK, I_ON_GRID, I_JDES, I_PENDING, I_TICK_PEND, I_HAVE_PREV, I_IB, I_N_EV, I_N_PK, I_N_STEPS,
 I_N_REJ, I_N_IRR, I_ZERO, I_N_REC, I_N_STICK, I_STATUS, I_KIND, I_LEVEL, I_TO_TICK, I_TICK_H,
 I_IS_END, I_N_PTS) = range(23)
N_SI = 23
#: Float loop state ``sf``: time [s], cap of irregular steps [s], pending event time [s], start and length
#: of the previous slip step [s], drive schedule value r, weight on bit [N], error bound [rad/s], last
#: stick time [s], stuck time in the second half [s], failure time [s], the current step's length [s]
#: and defect [rad/s²], the target time [s].
(F_T, F_IRR_CAP, F_T_PEND, F_T_PREV, F_TAU_PREV, F_R, F_W, F_ERR_SUM, F_STICK_T, F_STICK_ACC, F_T_FAIL,
 F_TAU, F_ERR, F_T_H) = range(14)
#: The bit-speed peak filter's state (:func:`stickslip.sim.common._peak_max`): 4 slots from here.
F_PK = 14
N_SF = 18

#: Integer counters of a run (``info_i``) and floats (``info_f``).
(INFO_STATUS, INFO_EVENTS, INFO_PEAKS, INFO_STEPS, INFO_REJECTED, INFO_IRREGULAR, INFO_MODE_END, INFO_MODE0,
 INFO_RECORDS, INFO_POINTS) = range(10)
N_INFO_I = 10
INFO_T_FAIL, INFO_ERROR_BOUND = 0, 1
N_INFO_F = 4
#: Columns of the per-run info of a batch (``batch_metrics(return_info=True)``).
BATCH_INFO = ("n_events", "n_steps", "n_rejected", "t_fail_s", "error_bound_rad_s", "n_points_computed")
#: Slots of the metric accumulator of :func:`stickslip.sim.common._metric_point` the kernel updates
#: at located peaks: largest bit speed of the second half, overall peak bit speed.
ACC_HI, ACC_LO, ACC_PEAK = 0, 1, 7
N_ACC = 10
#: Step-record integer columns: mode, level, output index of the step's start.
REC_MODE, REC_LEVEL, REC_OUT = 0, 1, 2

# --------------------------------------------------------------------------- packs

#: One prepared closed loop (see :class:`~stickslip.sim.modal.prepare.FastModel`): modal data per mode
#: (``[TAB_STICK]``, ``[TAB_SLIP]``), the step tables of every level (``[mode, level]``), the interior
#: tables, the output rows, the bounds of the interior metric points (``xeq … Csuf``, see
#: :func:`~stickslip.sim.modal.metric_bounds.skip_tables`) and the ladder: largest step ``H0`` [s], ``J``
#: levels, ``h = dt_out · 2^a``.
Tables = namedtuple("Tables", "lam nr im_idx W Winv beta_r beta_d chat_w chat_T chat_u t1row cby "
                              "Rt rhot Wgt Eend Prend Pdend Eint Print Pdint int_start Cint xeq Cabs eq_marg eq_ok "
                              "Csuf u_r bit H0 J a")
#: The table of one step: output rows at the evaluation points (R, rho, Wg) and the end update.
StepTable = namedtuple("StepTable", "R rho Wg E Pr Pd")
#: The parameters of one run.
Run = namedtuple("Run", "law_id par bp_t bp_tick r_vals w_vals T_end T_end_tick z0 n_out tol kappa_max "
                        "has_ref settle_end")
#: What one run writes (``record`` False: only the batch metrics, counters and status).
Record = namedtuple("Record", "record out_eta out_mode ev_t ev_kind ev_mode pk_t pk_w info_i info_f metrics "
                              "use_rec rec rec_i gstart gcap gcount")
#: The runs of a batch (per-run rows of the :class:`Run` fields).
Batch = namedtuple("Batch", "law_ids pars bp_t bp_tick r_vals w_vals n_bp T_ends T_end_ticks z0s n_outs tol "
                            "kappa_max has_ref settle_ends")
#: Scratch of a run: modal states, the step's node values and checks, Newton system, Hermite coefficients,
#: φ-function and table buffers, the irregular step tables per mode, recent event times, the metric
#: accumulator, the friction polynomial of the previous step and its extrapolation to this step and the
#: interior points of the two metric channels.
Work = namedtuple("Work", "xi xin xit eta z g yv ydv Fv dFv ychk f Jm rhs coef phib Et Prt Pdt "
                          "irr ev_recent acc g_prev gpred omb uub")
