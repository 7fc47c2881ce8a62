"""A second process that solves the chunks of ``bag process`` while this one reads and writes.

In chunks (:class:`~shoulder_ros.model.chunked.ChunkedStream`) a bag's time goes to two parts
of about the same size: the model's solve of each chunk, and everything around it (reading
and decoding the messages, the stream's per-sample checks and rate estimator, the output
messages' bytes and the bag writer). :class:`SolverProcess` runs the solves in a process of
its own, so both parts run at once on two cores: while it solves one chunk, this process
stages the next one and writes the one before.

The solver process builds the model and a stream from the same node parameters as this
process (:func:`shoulder_ros.runtime.model_from_parameters`, ``stream_from_parameters``: the
model is immutable, the stream's solver state starts as a fresh stream's) and solves the
chunks in the order they come, each with the solver state the chunks before it left
(:func:`~shoulder_ros.model.chunked.solve_inputs`). While it starts (a new interpreter, about
1-2 s) ``bag process`` solves the chunks itself, then hands over with the load-sharing warm
start those left (:meth:`SolverProcess.submit`). Its results are those of the in-process
chunked path bit for bit, apart from the compute times.

Anything unexpected (a chunk with a sample that is not finite, which the in-process path
would replay sample by sample; an exception; the process dying) raises :class:`PipelineLost`,
and ``bag process`` redoes the bag in one process (said in its summary).
"""

from __future__ import annotations

import time

__all__ = ["SolverProcess", "PipelineLost", "usable_cpus"]

#: how often a wait for the solver process checks that it still runs [s]
POLL_S = 0.2
#: the variables that set the BLAS threads of numpy's OpenBLAS (and of other BLAS builds)
_BLAS_THREADS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


class PipelineLost(RuntimeError):
    """The solver process cannot go on (its reason): the bag is redone in one process."""


def usable_cpus() -> int:
    """CPUs this process may run on (its affinity where the platform tells it)."""
    import os

    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def _serve(conn, parameters: dict):
    """The solver process: chunks in, results out, in order, until None or the pipe closes."""
    import signal

    import numpy as np

    from ..model.chunked import solve_inputs
    from ..runtime import model_from_parameters, stream_from_parameters

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's: it stops this process
    try:
        model = model_from_parameters(parameters)
        solver_state = stream_from_parameters(parameters, model).solver_state
    except Exception as err:  # noqa: BLE001 - reported to the parent, which redoes the bag itself
        conn.send(("failed", f"cannot build the model: {type(err).__name__}: {err}"))
        return
    try:
        conn.send(("ready", None))
        while True:
            item = conn.recv()
            if item is None:
                return
            inputs, warm = item
            if warm is not None:  # the warm start the chunks solved before by the parent left
                solver_state.warm_start = warm
            t0 = time.perf_counter()
            try:
                res = solve_inputs(model, inputs, solver_state)
                good = bool(np.all(res.finite))
            except Exception as err:  # noqa: BLE001 - reported to the parent
                conn.send(("failed", f"{type(err).__name__}: {err}"))
                return
            if not good:
                conn.send(("failed", "a sample's result is not finite"))
                return
            conn.send(("ok", (res, time.perf_counter() - t0)))
    except (EOFError, OSError):  # the parent is gone or closed the pipe: nothing more is wanted
        return


class SolverProcess:
    """The solver process of one bag: :meth:`submit` a chunk's inputs, :meth:`receive` its
    result, in turn (one chunk at a time in the process: the caller receives a chunk's result
    before it submits the next, so neither side ever waits to send); :meth:`close` ends it
    (also as a context manager)."""

    def __init__(self, parameters: dict):
        import multiprocessing as mp

        ctx = mp.get_context("spawn")  # a fresh interpreter: nothing of this process's threads
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(child, dict(parameters)), name="shoulder-stability-solver",
                                 daemon=True)
        # one thread of BLAS in it: the two processes have a core each, and BLAS threads waiting
        # for work would take the other's (measured: the same speed, less CPU); a value the user
        # set is kept
        import os

        saved = {k: os.environ.get(k) for k in _BLAS_THREADS}
        try:
            for k in _BLAS_THREADS:
                os.environ.setdefault(k, "1")
            self._proc.start()
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
        child.close()
        self.pending = 0
        self._ready = False

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    @property
    def ready(self) -> bool:
        """Whether the process has built its model and takes chunks (never waits; raises
        :class:`PipelineLost` when it could not start)."""
        if not self._ready and self._conn.poll(0):
            self._get()
            self._ready = True
        return self._ready

    def submit(self, inputs: dict, warm=None):
        """A chunk's inputs; ``warm``: the load-sharing warm start (``SolverState.warm_start``) to solve it from,
        when chunks before it were solved elsewhere (None: the one the process's chunks left)."""
        if self.pending:
            raise RuntimeError("receive the chunk in the solver process before submitting the next")
        try:
            self._conn.send((inputs, warm))
        except (OSError, EOFError) as err:
            raise PipelineLost(f"the solver process is gone ({self._exit()})") from err
        self.pending += 1

    def _get(self, should_stop=None):
        while not self._conn.poll(POLL_S):
            if should_stop is not None and should_stop():
                raise KeyboardInterrupt
            if not self._proc.is_alive() and not self._conn.poll(0):
                raise PipelineLost(f"the solver process died ({self._exit()})")
        try:
            kind, value = self._conn.recv()
        except (EOFError, OSError) as err:
            raise PipelineLost(f"the solver process died ({self._exit()})") from err
        if kind == "failed":
            raise PipelineLost(f"the solver process stopped: {value}")
        return value

    def receive(self, should_stop=None):
        """(result, solve time [s]) of the oldest chunk submitted and not yet received."""
        if not self._ready:
            self._get(should_stop)
            self._ready = True
        value = self._get(should_stop)
        self.pending -= 1
        return value

    def _exit(self) -> str:
        self._proc.join(1.0)
        code = self._proc.exitcode
        return "still running" if code is None else f"exit code {code}"

    def close(self):
        """Ends the process (at once when it still starts or solves a chunk: nothing of it is wanted)."""
        if self._proc is None:
            return
        if self._ready and not self.pending:
            try:
                self._conn.send(None)
            except (OSError, EOFError):
                pass
            self._proc.join(2.0)
        self._conn.close()
        if self._proc.is_alive():
            self._proc.kill()
            self._proc.join(5.0)
        self._proc = None

    @property
    def pid(self):
        return None if self._proc is None else self._proc.pid
