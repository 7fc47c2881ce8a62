"""A :class:`~.stream.StabilityStream` whose model solves run in chunks through the batch path.

Offline tools (``bag process``) know every sample before they need its result, so the costly
part of a sample, the model (kinematics, muscle paths, dynamics, load sharing, stability), can
run for many samples at once through :meth:`ShoulderModel.solve_state
<.core.ShoulderModel.solve_state>`, the batch entry point of the core. Everything whose order
matters stays per sample and is the stream's own state, in the order the samples arrive:

* :meth:`ChunkedStream.stage` does what :meth:`StabilityStream.process
  <.stream.StabilityStream.process>` does before its solve: input checks and rejections, the
  stamp choice, gap and loss counting, timeline resyncs, the causal rate estimator (and its
  ``rate_out_of_range`` rejection), and the look-up of the hand load and interaction wrench
  valid at the sample's stamp. Auxiliary inputs go to the stream between samples
  (:meth:`add_hand_load`, :meth:`add_wrench`) as they arrive, so every staged sample sees the
  loads the live node would have used.
* :meth:`ChunkedStream.solve` solves the staged samples in one batch, then, sample by sample
  in order, applies the anterior-instability hysteresis and updates the counters, exactly as
  the end of ``process``. The load-sharing problems of the chunk are solved one by one, in
  order, by the model's own warm-started solver (the one the stream uses), so that every
  decision the solver makes (which active set, balance possible or not) is the stream's.

The batch path evaluates the same expressions on arrays (:mod:`.vec3`), so the results agree
with the per-sample stream to rounding (tested to 1e-9 on every output field). A sample the
stream would reject after its solve (``solver_error``, ``non_finite_output``: never expected)
does not update the stream's last stamp, which changes how the samples after it are judged;
when a chunk holds one, the stream's state saved at the start of the chunk
(:meth:`StabilityStream.snapshot <.stream.StabilityStream.snapshot>`) is restored and the
chunk's messages are replayed through ``process`` one by one, so those rare cases are the
stream's exactly too.

Only the stream's public interface is used (``prepare``, ``mark_processed``, ``settling``,
``monitor``, ``solver_state``, ``snapshot``/``restore``); which samples the monitor judges, and
with which margin, is :func:`.stability.monitored` of the model settings, as in ``process``.

Memory is bounded by the chunk: nothing of a solved chunk is kept.
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass

import numpy as np

from .core import Result
from .kinematics import ArmState, girdle_of
from .loadsharing import SolveStatus
from .rotations import yxy_from_matrix
from .stability import StabilityState, monitored
from .stream import Rejection, StabilityStream, StreamOutput
from .validation import quote

__all__ = ["ChunkedStream", "SolvedChunk", "DEFAULT_CHUNK", "SOLVE_COUNTERS", "solve_inputs", "counters_at"]

#: samples solved together by default (a few MB of intermediate arrays)
DEFAULT_CHUNK = 1024

#: the counters of :class:`~.stream.StreamStats` that a chunk's solve updates (:meth:`ChunkedStream.finish`);
#: every other one is updated as the samples are staged
SOLVE_COUNTERS = ("processed", "compute_times", "bounded", "best_effort", "failed", "saturated", "unstable_samples",
                  "region_infeasible", "last_demand")


def solve_inputs(model, inputs: dict, solver_state) -> Result:
    """The model's results (a batch, before the hysteresis) of the staged samples ``inputs``
    (:meth:`ChunkedStream.take`), solved with ``solver_state`` in sample order, so that every
    decision of its warm-started solver is the one the stream's own solver makes."""
    R, w, a = inputs["R"], inputs["w"], inputs["a"]
    Rt = np.swapaxes(R, -1, -2)
    w_h = np.einsum("nij,nj->ni", Rt, w)
    a_h = np.einsum("nij,nj->ni", Rt, a)
    Rs, Rc = girdle_of(model.rhythm, model.anatomy.R_thorax_scapula_rest, R, yxy_from_matrix(R)[..., 1])
    state = ArmState(R, Rs, w_h, a_h, inputs["q"], Rc)
    solver_state.in_order = True
    try:
        return model.solve_state(state, hand_load_kg=inputs["hand"], external_force=inputs["F"],
                                 external_moment=inputs["M"], external_point=inputs["P"],
                                 elbow_flexion=inputs["elbow"], solver_state=solver_state)
    finally:
        solver_state.in_order = False


def counters_at(staged_stats, stats):
    """Counters as they stood when ``staged_stats`` was copied (:meth:`ChunkedStream.stats_now`),
    once the chunks staged by then are finished: the staging counters of that copy with the
    solve counters (:data:`SOLVE_COUNTERS`) of ``stats``, the stream's counters now."""
    out = copy.copy(staged_stats)
    for name in SOLVE_COUNTERS:
        setattr(out, name, getattr(stats, name))
    return out


@dataclass
class _Staged:
    stamp_ns: int
    from_receive: bool
    R: tuple
    w: tuple
    a: tuple
    q: np.ndarray
    hand: float
    wrench: tuple | None
    point: object  # the external point (None: the model's hand point for the sample's elbow)
    elbow: float | None
    settling: bool


class SolvedChunk:
    """The results of a chunk: a batch :class:`~.core.Result` (state with the hysteresis) and,
    per sample, what a :class:`~.stream.StreamOutput` holds besides its result."""

    def __init__(self, result, stamp_ns, from_receive, settling, hand_load_kg, wrench_applied, elbow):
        self.result = result
        self.stamp_ns = stamp_ns
        self.stamp_from_receive_time = from_receive
        self.settling = settling
        self.hand_load_kg = hand_load_kg
        self.wrench_applied = wrench_applied
        self.elbow_flexion = elbow

    @classmethod
    def empty(cls):
        return cls(None, np.zeros(0, dtype=np.int64), [], [], [], [], [])

    def __len__(self):
        return len(self.stamp_ns)

    def output(self, k: int) -> StreamOutput:
        """Sample ``k`` as the stream's output."""
        return StreamOutput(stamp_ns=int(self.stamp_ns[k]), result=self.result.sample(k),
                            stamp_from_receive_time=self.stamp_from_receive_time[k], settling=self.settling[k],
                            hand_load_kg=self.hand_load_kg[k], wrench_applied=self.wrench_applied[k],
                            elbow_flexion=self.elbow_flexion[k])

    __getitem__ = output


class ChunkedStream:
    """Chunked solves for a :class:`~.stream.StabilityStream` (its counters and state are the stream's).

    ``stream``: the stream (a fresh one, or one already fed); it must not be fed directly while
    samples are staged. ``chunk``: the number of staged samples at which :attr:`full` turns
    true (the caller then calls :meth:`solve`; nothing is solved implicitly).
    """

    def __init__(self, stream: StabilityStream, chunk: int = DEFAULT_CHUNK):
        if isinstance(chunk, bool) or not isinstance(chunk, int) or not 1 <= chunk <= 1_000_000:
            raise ValueError(f"chunk must be a whole number of samples in [1, 1000000], got {quote(chunk)}")
        self.stream = stream
        self.model = stream.model
        self.chunk = chunk
        self._staged: list[_Staged] = []
        self._events: list = []  # every call since the chunk started, to replay it if needed
        self._saved = None
        self.fallbacks = 0  # chunks replayed sample by sample
        self.replayed = None  # after a solve that replayed its chunk: the results, in order

    # -- state ---------------------------------------------------------------------------------
    @property
    def pending(self) -> int:
        """Samples staged and not solved yet."""
        return len(self._staged)

    @property
    def full(self) -> bool:
        return len(self._staged) >= self.chunk

    def _save(self):
        """The stream's state at the start of the chunk (once per chunk), for a replay."""
        if self._saved is None:
            self._saved = self.stream.snapshot()

    def _restore(self):
        self.stream.restore(self._saved)

    # -- auxiliary inputs (in arrival order, between the samples) -------------------------------
    def add_hand_load(self, stamp_ns: int, kg: float) -> Rejection | None:
        self._save()
        self._events.append(("hand", (stamp_ns, kg)))
        return self.stream.add_hand_load(stamp_ns, kg)

    def add_wrench(self, stamp_ns: int, frame_id: str, force, torque) -> Rejection | None:
        self._save()
        self._events.append(("wrench", (stamp_ns, frame_id, force, torque)))
        return self.stream.add_wrench(stamp_ns, frame_id, force, torque)

    # -- samples -------------------------------------------------------------------------------
    def stage(self, stamp_ns: int, names, positions, velocities=(), receive_ns: int | None = None,
              monotonic_s: float | None = None, queued_ns: int | None = None):
        """Take one sample: a :class:`~.stream.Rejection` now, or the index of its result in the
        list :meth:`solve` returns.

        Everything :meth:`StabilityStream.process <.stream.StabilityStream.process>` does before
        its solve, by the same code (:meth:`StabilityStream.prepare <.stream.StabilityStream.prepare>`);
        the arguments are those of ``process``.
        """
        self._save()
        s = self.stream
        self._events.append(("sample", (stamp_ns, names, positions, velocities, receive_ns, monotonic_s, queued_ns)))
        p = s.prepare(stamp_ns, names, positions, velocities, receive_ns, monotonic_s, queued_ns)
        if isinstance(p, Rejection):
            return p
        s.mark_processed(p.stamp_ns)  # as after a solve; a sample rejected after it replays the chunk
        self._staged.append(_Staged(p.stamp_ns, p.from_receive, p.R, p.w, p.a, p.q, float(p.hand), p.wrench, p.point,
                                    p.elbow, s.settling))
        return len(self._staged) - 1

    def _batch(self) -> Result:
        """The model's results of the staged samples (one batch), before the hysteresis."""
        return solve_inputs(self.model, self._inputs(), self.stream.solver_state)

    def _inputs(self) -> dict:
        """The staged samples as the arrays :func:`solve_inputs` takes (None when none is staged)."""
        S = self._staged
        if not S:
            return None
        n = len(S)
        out = {"R": np.array([x.R for x in S], dtype=float), "w": np.array([x.w for x in S], dtype=float),
               "a": np.array([x.a for x in S], dtype=float), "q": np.array([x.q for x in S], dtype=float),
               "hand": np.array([x.hand for x in S], dtype=float),
               "elbow": None if S[0].elbow is None else np.array([x.elbow for x in S], dtype=float),
               "F": None, "M": None, "P": None}
        if any(x.wrench is not None for x in S):
            model = self.model
            F = np.zeros((n, 3))
            M = np.zeros((n, 3))
            P = np.empty((n, 3))
            hand_point = None
            for k, x in enumerate(S):
                if x.wrench is not None:
                    F[k], M[k] = x.wrench[0], x.wrench[1]
                if x.point is not None:
                    P[k] = x.point
                elif x.elbow is not None and x.elbow != 0.0:
                    if hand_point is None:
                        from .dynamics import flexed_hand_point

                        hand_point = flexed_hand_point(model.anatomy.arm, out["elbow"])
                    P[k] = hand_point[k]
                else:
                    P[k] = model.default_external_point
            out.update(F=F, M=M, P=P)
        return out

    def solve(self):
        """Solve the staged samples: a :class:`SolvedChunk` (indexed by the indices :meth:`stage`
        returned), or None when the chunk had to be replayed.

        A replay (a sample the stream rejects after its solve, see the module text) runs the
        chunk's messages again through ``StabilityStream.process`` from the state saved at its
        start; :attr:`replayed` then holds the result of every :meth:`stage` call of the chunk in
        order (:class:`~.stream.StreamOutput` or :class:`~.stream.Rejection`, those :meth:`stage`
        returned at once included, and they may differ from those).
        """
        self.replayed = None
        S = self._staged
        if not S:
            self._reset_chunk()
            return SolvedChunk.empty()
        t0 = time.perf_counter()
        try:
            res = self._batch()
            good = bool(np.all(res.finite))
        except Exception:  # noqa: BLE001 - the stream's per-sample path says which sample and why
            good = False
        if not good:
            self._replay()
            return None
        chunk = self._finish(S, res, time.perf_counter() - t0)
        self._reset_chunk()
        return chunk

    # -- solved elsewhere (a solver process) ------------------------------------------------------
    def take(self):
        """The staged samples handed over to be solved elsewhere: (inputs, ticket).

        ``inputs`` (None when nothing is staged) go to :func:`solve_inputs` with a solver state
        that has solved every earlier chunk, in order, and nothing else (that of a stream built
        as this one, fed only those chunks); :meth:`finish` then takes the ticket and the
        result. The chunk is reset: the next samples can be staged at once. A chunk solved this
        way cannot be replayed (the caller redoes the whole input instead).
        """
        ticket = self._staged
        inputs = self._inputs()
        self._reset_chunk()
        return inputs, ticket

    def finish(self, ticket, solved=None) -> SolvedChunk:
        """The :class:`SolvedChunk` of a chunk :meth:`take` handed over, from ``solved``: its
        result (every sample finite: the caller checks) and solve time [s], or None for a chunk
        with no sample; applies the hysteresis and the counters as :meth:`solve` does. Chunks
        are finished in the order they were taken."""
        if not ticket:
            return SolvedChunk.empty()
        res, seconds = solved
        return self._finish(ticket, res, seconds)

    def stats_now(self):
        """A copy of the stream's counters now (those of the staged samples' checks included)."""
        return copy.deepcopy(self.stream.stats)

    def _finish(self, S, res, seconds) -> SolvedChunk:
        s = self.stream
        st = s.stats
        judged, margin = monitored(self.model.settings, res)
        judged = np.asarray(judged, dtype=bool).tolist()
        margin = np.asarray(margin, dtype=float).tolist()
        n = len(S)
        dt = seconds / n
        mon = s.monitor
        state = [mon.update(j, m) for j, m in zip(judged, margin)]
        res.state = np.array(state, dtype=np.int64)
        res.compute_time = np.full(n, dt)
        status = res.status
        st.processed += n
        st.compute_times.extend([dt] * min(n, st.compute_times.maxlen or n))
        st.bounded += int(np.sum(status == SolveStatus.BOUNDED))
        st.best_effort += int(np.sum(status == SolveStatus.BEST_EFFORT))
        st.failed += int(np.sum(status == SolveStatus.FAILED))
        st.saturated += int(np.sum(res.saturated))
        st.unstable_samples += state.count(int(StabilityState.UNSTABLE))
        st.region_infeasible += int(np.sum(~np.asarray(res.stability_feasible, dtype=bool)))
        st.last_demand = float(res.stability_demand[-1])
        return SolvedChunk(res, np.array([x.stamp_ns for x in S], dtype=np.int64),
                           [x.from_receive for x in S], [x.settling for x in S], [x.hand for x in S],
                           [x.wrench is not None for x in S], [x.elbow for x in S])

    def _reset_chunk(self):
        self._staged = []
        self._events = []
        self._saved = None

    def _replay(self):
        """The chunk again through ``StabilityStream.process``, from the state saved at its start."""
        self.fallbacks += 1
        self._restore()
        s = self.stream
        out = []
        for kind, args in self._events:
            if kind == "sample":
                out.append(s.process(*args))
            elif kind == "hand":
                s.add_hand_load(*args)
            else:
                s.add_wrench(*args)
        self._reset_chunk()
        self.replayed = out
