"""The numba engine: the scipy engine's hybrid loop, compiled (docs/engines.md).

Its interface is that of every engine: :func:`run` (one run of a validated
:class:`~supervisory.engine.problem.Problem`), :func:`run_batch` (many initial states, on
threads) and :func:`check` (validate and compile without running).  Inside, one module per job:

* :mod:`.primitives`: the system-function signature, intrinsics, jit decorators, the compiled rules;
* :mod:`.kernel` and the generated :mod:`.dop853`: the Runge–Kutta step, error norm, dense output;
* :mod:`.roots`: root and extremum search on a step's dense output;
* :mod:`.events`: supervisor events, peaks, retries and the lazy dense output of one step;
* :mod:`.loop`: the hybrid loop of one run and of a batch on one thread;
* :mod:`.layout`: the layout of the loop's option and output arrays;
* :mod:`.sysfn`: the user's functions as one compiled system function, cached on disk;
* :mod:`.sysfn_source`: the generated source of that system function;
* :mod:`.expm_loop` and :mod:`.taylor`: method ``"expm"``'s loop (a linear family's exact propagators) and its
  Taylor dense output;
* :mod:`.driver`: problem → arrays → kernel → results.
* :mod:`.precompile`: a cold kernel compile on two cores (a helper process compiles the callees).

Importing this package imports numba.
"""

from .driver import check, run, run_batch
from .sysfn import COMPILE_STATS

__all__ = ["run", "run_batch", "check", "COMPILE_STATS"]
