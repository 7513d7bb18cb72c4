"""The layout of the compiled loop's arrays: outputs, saved state, options, status codes.

:func:`supervisory.engine.numba.loop.simulate_core` reads its options from ``opt_f`` / ``opt_i``
(indices ``OF_*`` / ``OI_*``) and writes its results into ``fo`` / ``io`` (``F_*`` / ``I_*``);
after them, ``FS_*`` / ``IS_*`` hold the state of a run stopped by a full log, so that it
resumes exactly where it stopped.
"""

from __future__ import annotations

import numpy as np

from ...core.result import Status
from ..status import CODES
from .primitives import KIND_DOP853, SEG_SIZE

# status codes: the index of the status in engine.status.CODES (= core.result.STATUS_NAMES);
# ST_LOG_FULL is internal (the log is grown and the run resumed)
ST_COMPLETED, ST_MAX_SWITCHES, ST_NON_FINITE, ST_STEP_SIZE, ST_BLOW_UP, ST_USER_ERROR = (
    CODES.index(Status.COMPLETED), CODES.index(Status.MAX_SWITCHES), CODES.index(Status.NON_FINITE),
    CODES.index(Status.STEP_SIZE), CODES.index(Status.BLOW_UP), CODES.index(Status.USER_ERROR))
ST_INTERRUPTED = CODES.index(Status.INTERRUPTED)  # a signal handler raised (primitives.signal_raised)
ST_LOG_FULL = len(CODES)
# what a user_error status is about (io[I_MSG]): a dwell time out of range, a result of the wrong length
UE_DWELL, UE_LENGTH = 0, 1

# float outputs
F_INT_Y2, F_INT_U2, F_INT_TAIL_Y2, F_PEAK_Y, F_PEAK_U, F_SETTLE, F_TFINAL, F_TFAIL, F_TLAST, F_MINGAP, F_BADVAL, F_BADS = range(12)
NFO = 12
# int outputs (I_DENSE_REJECT: steps rejected because their dense output was inconsistent, engine/dense_check.py)
# (I_SMP_N, I_SMP_FLIPS: a sampled supervisor's samples taken and noise flips, docs/sampled.md)
(I_STATUS, I_STEPS, I_RHS, I_Q0, I_NSW, I_NSAMP, I_FAILMODE, I_MSG, I_QFINAL, I_BADQ, I_NLOG,
 I_DENSE_REJECT, I_SMP_N, I_SMP_FLIPS) = range(14)
NIO = 14
# the saved state of a run stopped by a full log (after the outputs in ``fo`` / ``io``)
(FS_T, FS_S, FS_LO, FS_HI, FS_DWELL_END, FS_LAST_SW, FS_MIN_GAP, FS_PEAK_Y, FS_PEAK_U, FS_SETTLE_T, FS_T_RUN,
 FS_H_PREV) = range(NFO, NFO + 12)
# a sampled supervisor's pending effect time and the end of its dwell
FS_SMP_PEND_T, FS_SMP_UNTIL = range(NFO + 12, NFO + 14)
NFO_ALL = NFO + 14
# (IS_DIR0: the direction of s after the last switch while its first sub-interval is unchecked)
I_RESUME, IS_Q, IS_TAIL, IS_LO_T, IS_HI_T, IS_NSW, IS_STEPS, IS_RHS, IS_IE, IS_IB, IS_DIR0 = range(NIO, NIO + 11)
# a sampled supervisor's state (engine/numba/sampled.py; kept across a resume like the rest): the next
# sample, whether a decision is pending, its interval, the decided interval, the noise flips
IS_SMP_K, IS_SMP_PEND, IS_SMP_PEND_Q, IS_SMP_QDEC, IS_SMP_FLIPS = range(NIO + 11, NIO + 16)
NIO_ALL = NIO + 16
# scalar options (``opt_f`` / ``opt_i`` of simulate_core)
OF_T0, OF_T1, OF_RTOL, OF_MAX_STEP, OF_FIRST_STEP, OF_SETTLE, OF_TAIL, OF_BLOW, OF_ERR_EXP, OF_PERIOD, OF_DELAY = range(11)
NOF = 11
(OI_KIND, OI_NS, OI_ORDER_E, OI_MAX_SWITCHES, OI_MAX_STEPS, OI_NEV, OI_SUP_KIND, OI_KEEP_LOG,
 OI_RESTART, OI_LAZY, OI_GEN, OI_SAMPLED, OI_HOLD, OI_NU, OI_ABORT, OI_POLL) = range(16)
NOI = 16
# OI_ABORT: set by the caller while the kernel runs (a batch's own copy of the options: Ctrl-C in the main thread
# stops the runs in the worker threads, which see no signal); read where the kernel looks for signals.
# OI_POLL: 1 when the run is on the main thread, the only one whose signal handlers run (events._interrupted:
# elsewhere the look would take the GIL for nothing, and wait for it behind a busy thread)
# OI_SAMPLED: 1 for a sampled supervisor (docs/sampled.md; OF_PERIOD, OF_DELAY)
# OI_HOLD: 1 when it holds the control (its held and pending control in ``work``: :func:`hold_size`);
# OI_NU: the longest control of the system's modes (0 without a held control)
# a held control in ``work`` (after the segment descriptor): ``hb`` = [mode, u...], the mode in effect and its
# held control (what sysfn op 0 reads at the address -m, primitives.addr_of), then ``hp`` = the norm of the
# held control, the norm of the pending one (a decision not yet in effect), then the pending control itself
HP_NORM, HP_PEND_NORM, HP_PEND = range(3)
# OI_GEN: 1 when the tableau arrays are exactly DOP853's (dop853.dop853_matches, checked in Python):
# the generated kernels with literal coefficients run
#: lazy dense output (DOP853): a step is screened on the Hermite part only within ``LZ_AGE`` steps of
#: the last calibration, with the calibrated gap to the full dense output times ``LZ_SF``
LZ_AGE = 16
LZ_SF = 16.0
RESTART_SELECT = 0  # restart_step="select": scipy's select_initial_step after each switch
RESTART_PREVIOUS = 1  # restart_step="previous": the last accepted step's step-size proposal
RESTART_CODES = {"select": RESTART_SELECT, "previous": RESTART_PREVIOUS}


def work_size(a: dict, n: int) -> int:
    """Length of the ``work`` array of :func:`simulate_core` (its layout is in simulate_core)."""
    N = n + 3
    A = a["tab"][0]
    S = A.shape[0]
    nF = 7 if a["kind"] == KIND_DOP853 else a["tab"][5].shape[1]
    n_ev = a["n_ev"]
    return (S * N + nF * N + 8 * N + 2 * (n_ev + 1) + (n_ev + 1) * N + n_ev + (n_ev + 1) + SEG_SIZE + a["n_out"]
            + sum(hold_size(n, a["nu"]) if a["hold"] else (0, 0)))


def hold_size(n: int, nu: int) -> tuple[int, int]:
    """The floats a held control adds to ``work``: ``hb`` (the mode and its held control) and ``hp`` (``HP_*``)."""
    return 1 + nu, HP_PEND + nu


def new_outputs(n: int):
    """Fresh ``fo``, ``io`` and ``x_last`` arrays for :func:`simulate_core`."""
    return np.zeros(NFO_ALL), np.zeros(NIO_ALL, np.int64), np.zeros(n)
