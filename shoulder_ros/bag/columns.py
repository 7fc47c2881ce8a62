"""The per-sample output messages of a chunk of results, as CDR bytes, all samples at once.

For one run (one model, frame and load-sharing mode) every per-sample message of
:func:`shoulder_ros.outputs.sample_messages` has a fixed layout: its strings (frame, muscle and
group names, mode, measure) and sequence lengths do not change from sample to sample, only its
numbers do. :class:`ChunkEncoder` learns that layout once from a real sample: it serialises the
sample's messages with :func:`shoulder_ros.codec.serialize` (the bytes the node publishes) and
finds the byte offset and width of every per-sample field by changing that one field and
comparing the bytes. A chunk of results (a batch :class:`~shoulder_ros.model.core.Result`) is
then written into a copy of the template per sample, one column per field, with numpy.

Which result field fills which message field is stated once, in :func:`_columns`, mirroring
:func:`shoulder_ros.outputs.stability_estimate` and :func:`shoulder_ros.outputs.sample_messages`.
A message field that this table does not name (a field added to the messages later) makes the
encoder refuse the run (:attr:`ChunkEncoder.ok` false, the per-sample dictionaries are used
instead), and :meth:`ChunkEncoder.encode` checks the first sample of every chunk against the
per-sample path byte for byte, so the two paths cannot drift apart unnoticed.
"""

from __future__ import annotations

import dataclasses
import struct

import numpy as np

from .. import outputs
from ..codec import MessageBuildError, serialize
from ..model.stability import StabilityState

__all__ = ["ChunkEncoder"]

#: numeric fields of the messages that are the same for every sample of a run
_CONSTANT = {("layout", "dim", 0, "size"), ("layout", "dim", 0, "stride"), ("layout", "data_offset")}


def _leaves(value, path=()):
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _leaves(v, path + (k,))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from _leaves(v, path + (i,))
    else:
        yield path, value


def _set(d, path, value):
    for p in path[:-1]:
        d = d[p]
    d[path[-1]] = value


def _copy(d):
    if isinstance(d, dict):
        return {k: _copy(v) for k, v in d.items()}
    if isinstance(d, list):
        return [_copy(v) for v in d]
    return d


def _vec(prefix, a):
    return {prefix + (c,): a[:, i] for i, c in enumerate("xyz")}


def _locus(prefix, valid, xy):
    return {prefix + ("valid",): valid, prefix + ("anterior",): xy[:, 0], prefix + ("superior",): xy[:, 1]}


def _header(sec, nsec):
    return {("header", "stamp", "sec"): sec, ("header", "stamp", "nanosec"): nsec}


def _columns(r, stamp_ns) -> dict:
    """topic -> {message field path: (N,) column} for a batch result ``r`` and its stamps."""
    sec, nsec = np.divmod(np.asarray(stamp_ns, dtype=np.int64), 1_000_000_000)
    head = _header(sec, nsec)
    state = np.asarray(r.state, dtype=np.int64)
    valid = np.asarray(r.valid, dtype=bool)
    unstable = (state == int(StabilityState.UNSTABLE)) & valid
    M = r.muscle_forces.shape[1]
    G = r.group_forces.shape[1]
    est = dict(head)
    est.update({("state",): state, ("anterior_instability",): unstable, ("valid",): valid,
                ("hand_load",): r.hand_load_kg, ("contact_force_magnitude",): r.contact_force_magnitude,
                ("contact_force_body_weight",): r.contact_force_bw, ("anterior_angle",): r.anterior_angle,
                ("superior_angle",): r.superior_angle, ("anterior_margin",): r.anterior_margin,
                ("inside_stability_region",): r.inside_region, ("solver_status",): r.status,
                ("moment_residual",): r.moment_residual, ("stability_demand",): r.stability_demand,
                ("stability_demand_rotator_cuff",): r.stability_demand_cuff,
                ("stability_demand_deltoid",): r.stability_demand_deltoid,
                ("stability_feasible",): r.stability_feasible, ("anterior_capacity_used",): r.anterior_capacity,
                ("anterior_capacity_feasible",): r.anterior_capacity_feasible, ("compute_time",): r.compute_time})
    for i in range(3):
        est[("humerothoracic_angles", i)] = r.humerothoracic[:, i]
        est[("glenohumeral_angles", i)] = r.glenohumeral[:, i]
    for j in range(M):
        est[("muscle_forces", j)] = r.muscle_forces[:, j]
        est[("muscle_stresses", j)] = r.muscle_stresses[:, j]
        est[("muscle_anterior_angles", j)] = r.muscle_anterior_angles[:, j]
        est[("muscle_wrapped", j)] = r.muscle_wrapped[:, j]
    est.update(_vec(("contact_force",), r.contact_force))
    est.update(_locus(("contact_locus",), r.contact_locus_valid, r.contact_locus))
    est.update(_vec(("rotator_cuff", "force"), r.rotator_cuff_force))
    est.update(_vec(("rotator_cuff", "torque"), r.rotator_cuff_moment))
    est.update(_locus(("rotator_cuff_locus",), r.rotator_cuff_locus_valid, r.rotator_cuff_locus))
    est.update(_vec(("deltoid", "force"), r.deltoid_force))
    est.update(_vec(("deltoid", "torque"), r.deltoid_moment))
    est.update(_locus(("deltoid_locus",), r.deltoid_locus_valid, r.deltoid_locus))
    for k in range(G):
        est.update(_vec(("group_wrenches", k, "force"), r.group_forces[:, k]))
        est.update(_vec(("group_wrenches", k, "torque"), r.group_moments[:, k]))
        est.update(_locus(("group_loci", k), r.group_locus_valid[:, k], r.group_locus[:, k]))
    zero = np.zeros((len(state), 3))
    named = dict(head)
    for j in range(M):
        named[("muscles", j, "force")] = r.muscle_forces[:, j]
        named[("muscles", j, "activation")] = r.activations[:, j]
        named[("muscles", j, "stress")] = r.muscle_stresses[:, j]

    def wrench(force, torque):
        d = dict(head)
        d.update(_vec(("wrench", "force"), force))
        d.update(_vec(("wrench", "torque"), torque))
        return d

    return {
        outputs.CONTACT_TOPIC: wrench(r.contact_force, zero),
        outputs.CUFF_TOPIC: wrench(r.rotator_cuff_force, r.rotator_cuff_moment),
        outputs.DELTOID_TOPIC: wrench(r.deltoid_force, r.deltoid_moment),
        outputs.MUSCLE_TOPIC: {("data", j): r.muscle_forces[:, j] for j in range(M)},
        outputs.NAMED_MUSCLE_TOPIC: named,
        outputs.FLAG_TOPIC: {("data",): unstable},
        outputs.STABILITY_TOPIC: est,
    }


class _Layout:
    """One topic's template bytes and, per per-sample field, (offset, numpy dtype)."""

    def __init__(self, typename, template: dict, paths, store):
        self.typename = typename
        base = _copy(template)
        kinds = {}
        for path, v in _leaves(base):
            if path in paths:
                kinds[path] = type(v)
                _set(base, path, False if isinstance(v, bool) else (0 if isinstance(v, int) else 0.0))
        self.template = serialize(typename, base, store)
        t = np.frombuffer(self.template, dtype=np.uint8)
        self.size = len(self.template)
        self.fields = []
        for path in paths:
            kind = kinds[path]
            if kind is bool:
                probes = [(True, np.dtype(np.uint8))]
            elif kind is float:
                probes = [(-1.2345678901234567e-250, np.dtype("<f8"))]
            else:  # an integer: the widest probe that fits, every one of its bytes non-zero
                probes = [(0x01020304, np.dtype("<i4")), (0x0102, np.dtype("<i2")), (0x01, np.dtype("<i1"))]
            for value, dtype in probes:
                d = _copy(base)
                _set(d, path, value)
                try:
                    raw = serialize(typename, d, store)
                except (MessageBuildError, struct.error, OverflowError):  # too wide for the field
                    continue
                if len(raw) != self.size:
                    raise ValueError(f"{typename} {path}: the message size depends on the value")
                diff = np.flatnonzero(np.frombuffer(raw, dtype=np.uint8) != t)
                if diff.size == 0:
                    raise ValueError(f"{typename} {path}: no byte changes with the value")
                off = int(diff[0])
                if diff.tolist() != list(range(off, off + dtype.itemsize)):
                    if kind is int:
                        continue  # a narrower field took part of the probe: the next, narrower probe
                    raise ValueError(f"{typename} {path}: the value changed other bytes than its own")
                self.fields.append((path, off, dtype))
                break
            else:
                raise ValueError(f"{typename} {path}: no probe value fits the field")

    def encode(self, cols: dict, n: int) -> np.ndarray:
        buf = np.empty((n, self.size), dtype=np.uint8)
        buf[:] = np.frombuffer(self.template, dtype=np.uint8)
        for path, off, dtype in self.fields:
            col = np.asarray(cols[path])
            if dtype.kind == "f":
                v = col.astype(dtype, copy=False)
            elif dtype.kind == "u":  # bool
                v = col.astype(bool).astype(np.uint8)
            else:
                v = col.astype(np.int64).astype(dtype)
            buf[:, off:off + dtype.itemsize] = np.ascontiguousarray(v).reshape(n, 1).view(np.uint8)
        return buf


class ChunkEncoder:
    """CDR bytes of every per-sample message of a chunk, laid out once per run from a real sample.

    ``topics``: the relative names (of :data:`~shoulder_ros.outputs.TOPICS`) to encode, e.g. the
    node's ``output_topics``; None: all.

    ``ok`` is false when the layout could not be learnt (then :meth:`encode` returns None and
    the caller builds the messages sample by sample). ``checked``/``mismatches`` count the
    samples compared byte for byte with the per-sample path.
    """

    def __init__(self, first, frame_id: str, mode: str, model, store, topics=None):
        self.frame_id, self.mode, self.model, self.store = frame_id, mode, model, store
        self.topics = None if topics is None else tuple(topics)  # relative names; None: every topic
        self.checked = 0
        self.mismatches = 0
        self.layouts = None
        try:
            msgs = outputs.sample_messages(first, frame_id, mode, model, self.topics)
            cols = _columns(_one(first.result), [first.stamp_ns])
            layouts = []
            for rel, typ, fields in msgs:
                numeric = {p for p, v in _leaves(fields) if isinstance(v, (bool, int, float))}
                mapped = set(cols[rel])
                if numeric - mapped - _CONSTANT or mapped - numeric:
                    return  # a field the table does not know: the per-sample path
                layouts.append((rel, _Layout(typ, fields, sorted(mapped, key=str), store)))
            self.layouts = layouts
        except (ValueError, KeyError, TypeError, IndexError):
            self.layouts = None

    @property
    def ok(self) -> bool:
        return self.layouts is not None

    def encode(self, chunk):
        """[(relative topic, (N, size) uint8 array)] of the chunk's messages, or None (see ``ok``).

        The first sample is compared with its per-sample messages; a difference disables the
        encoder for the rest of the run (and returns None).
        """
        if not self.ok:
            return None
        n = len(chunk)
        cols = _columns(chunk.result, chunk.stamp_ns)
        out = [(rel, lay.encode(cols[rel], n)) for rel, lay in self.layouts]
        try:
            ref = [serialize(typ, fields, self.store) for _, typ, fields in
                   outputs.sample_messages(chunk.output(0), self.frame_id, self.mode, self.model, self.topics)]
        except MessageBuildError:  # the per-sample path counts and reports it
            return None
        self.checked += 1
        if any(buf[0].tobytes() != raw for (_, buf), raw in zip(out, ref)):
            self.mismatches += 1
            self.layouts = None
            return None
        return out


def _one(r):
    """A one-sample batch of a single-sample Result."""
    from ..model.core import Result

    return Result(**{f.name: np.asarray(getattr(r, f.name))[None, ...] for f in dataclasses.fields(Result)})

