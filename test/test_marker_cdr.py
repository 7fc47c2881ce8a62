"""The markers' CDR bytes from a template (codec.TemplateWriter) equal rosbags' own serialisation.

``bag process`` writes the marker arrays of a run through a writer that copies the bytes of the
first marker array and writes in only what changes from sample to sample
(``outputs.MARKER_SAMPLE_FIELDS``). Here its bytes are compared with rosbags' serialiser of the
message ``codec.build`` makes (the reference every CDR writer of the package is held to) for
real stream outputs and for odd ones: zero forces, invalid loci, every state, texts of every
length, extreme stamps; and a dict that differs anywhere else, or holds values the fast path
does not take, still gets serialize()'s bytes or its error.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from shoulder_ros import codec, outputs
from shoulder_ros.model.stability import StabilityState

from msg_samples import stream_run

MT = outputs.MARKERS_TYPE


@pytest.fixture(scope="module")
def run():
    model, _, outs = stream_run()
    return model, outs


def rosbags_bytes(fields, store):
    return bytes(store.serialize_cdr(codec.build(MT, fields, store), MT))


def with_result(out, **changes):
    return dataclasses.replace(out, result=dataclasses.replace(out.result, **changes))


def odd_outputs(outs):
    """Outputs the motion does not give: zero forces, invalid loci, every state, extreme stamps."""
    o = outs[len(outs) // 2]
    r = o.result
    zero3 = np.zeros(3)
    yield with_result(o, contact_force=zero3, contact_force_magnitude=0.0, rotator_cuff_force=zero3,
                      deltoid_force=zero3)
    yield with_result(o, contact_locus_valid=False, rotator_cuff_locus_valid=False, deltoid_locus_valid=False)
    yield with_result(o, contact_locus_valid=True, rotator_cuff_locus_valid=False, deltoid_locus_valid=True)
    yield with_result(o, contact_locus=np.array([1.0, 1.0]))  # off the fossa sphere: z = -0.0
    yield with_result(o, contact_force=-np.asarray(r.contact_force), anterior_margin=-0.5,
                      contact_force_magnitude=12345.678)
    for state in StabilityState:
        yield with_result(o, state=state)
    for margin, magnitude in ((0.0, 0.0), (-1e-9, 0.4), (3.0, 1e7), (1e-300, 9.5), (-3.14159, 123456789.0)):
        yield with_result(o, anterior_margin=margin, contact_force_magnitude=magnitude)  # texts of every length
    for state in StabilityState:
        for k in range(10):
            yield with_result(o, state=state, anterior_margin=-0.37 * k, contact_force_magnitude=10.0 ** k)
    for stamp in (0, 1, 999_999_999, 2**31 * 1_000_000_000 - 1, 1_700_000_000_123_456_789):
        yield dataclasses.replace(o, stamp_ns=stamp)


def test_marker_bytes_equal_rosbags_serialisation(run):
    model, outs = run
    store = codec.typestore()
    writer = None
    samples = list(outs) + list(odd_outputs(outs))
    lengths = set()
    for k, out in enumerate(samples):
        fields = outputs.marker_array(out, model.anatomy, "glenoid")
        if writer is None:
            writer = codec.TemplateWriter(MT, fields, outputs.MARKER_SAMPLE_FIELDS, store, check=0)
        got = writer.write(fields)
        assert got == rosbags_bytes(fields, store), (k, fields["markers"][5]["text"])
        assert got == codec.serialize(MT, fields, store)
        lengths.add(len(fields["markers"][5]["text"]) % 8)
    assert writer.slow == 0 and writer.fast == len(samples)  # every one through the template
    assert lengths == set(range(8))  # the bytes after the text at every alignment


def test_a_template_from_an_odd_sample_and_another_frame(run):
    model, outs = run
    store = codec.typestore()
    odd = list(odd_outputs(outs))
    first = outputs.marker_array(odd[1], model.anatomy, "glenoid_r")  # every locus invalid: DELETE markers
    writer = codec.TemplateWriter(MT, first, outputs.MARKER_SAMPLE_FIELDS, store)
    for out in outs[::7] + odd:
        fields = outputs.marker_array(out, model.anatomy, "glenoid_r")
        assert writer.write(fields) == rosbags_bytes(fields, store)
    assert writer.slow == 0 and writer.mismatches == 0


def test_a_dict_that_differs_elsewhere_or_does_not_fit_gets_serialize_bytes_or_its_error(run):
    model, outs = run
    store = codec.typestore()
    fields = outputs.marker_array(outs[3], model.anatomy)
    writer = codec.TemplateWriter(MT, fields, outputs.MARKER_SAMPLE_FIELDS, store)

    def changed(edit):
        d = outputs.marker_array(outs[9], model.anatomy)
        edit(d)
        return d

    other = [
        changed(lambda d: d["markers"][0]["header"].update(frame_id="world")),  # a constant string
        changed(lambda d: d["markers"][0]["points"].pop()),  # a sequence length
        changed(lambda d: d["markers"][0]["points"][5].update(z=0.5)),  # a constant number deep inside
        changed(lambda d: d["markers"][2]["color"].update(a=0.5)),
        changed(lambda d: d["markers"].append(dict(d["markers"][1], id=7))),  # one more marker
        changed(lambda d: d["markers"][4]["points"][1].update(x=np.float64(0.25))),  # numpy value: build() converts
        changed(lambda d: d["markers"][1].update(action=np.int32(2))),
        changed(lambda d: d["markers"][5].update(text="état ü")),  # not ASCII
        changed(lambda d: d["markers"][1]["pose"]["position"].update(y=1)),  # an int for a float64
        changed(lambda d: d["markers"][3].pop("lifetime")),  # a field left to its default
    ]
    for d in other:
        assert writer.write(d) == rosbags_bytes(d, store)
    assert writer.slow == len(other) - 1  # the non-ASCII text is taken as it is
    for bad, field in ((lambda d: d["markers"][1]["pose"]["position"].update(x=float("nan")), "position.x"),
                       (lambda d: d["markers"][4]["points"][1].update(z=float("inf")), "points[1].z"),
                       (lambda d: d["markers"][0]["header"]["stamp"].update(sec=2**31), "sec"),
                       (lambda d: d["markers"][2].update(action=True), "action"),
                       (lambda d: d["markers"][5].update(text=5), "text")):
        d = changed(bad)
        with pytest.raises(codec.MessageBuildError) as err:
            codec.serialize(MT, d, store)
        with pytest.raises(codec.MessageBuildError) as got:
            writer.write(d)
        assert str(got.value) == str(err.value) and field in str(got.value)


def test_a_template_it_cannot_use_is_refused_with_the_field_named(run):
    model, outs = run
    store = codec.typestore()
    fields = outputs.marker_array(outs[0], model.anatomy)
    with pytest.raises(ValueError, match="no field"):
        codec.TemplateWriter(MT, fields, [("markers", 9, "action")], store)
    with pytest.raises(ValueError, match="at most one changing string"):
        codec.TemplateWriter(MT, fields, [("markers", 5, "text"), ("markers", 4, "text")], store)
    with pytest.raises(ValueError, match="after every changing number"):
        codec.TemplateWriter(MT, fields, [("markers", 4, "text"), ("markers", 5, "action")], store)
    with pytest.raises(ValueError, match="float64"):  # colours are float32
        codec.TemplateWriter(MT, fields, [("markers", 1, "color", "r")], store)
    with pytest.raises(ValueError, match="a number, bool or string"):
        codec.TemplateWriter(MT, fields, [("markers", 1, "pose")], store)
    fields["markers"][1]["pose"]["position"]["x"] = float("nan")
    with pytest.raises(codec.MessageBuildError):
        codec.TemplateWriter(MT, fields, outputs.MARKER_SAMPLE_FIELDS, store)


def test_a_difference_from_serialize_turns_the_fast_path_off(run):
    model, outs = run
    store = codec.typestore()
    writer = codec.TemplateWriter(MT, outputs.marker_array(outs[0], model.anatomy), outputs.MARKER_SAMPLE_FIELDS,
                                  store, check=2)
    prefix = writer._write.__globals__["PREFIX"]
    writer._write.__globals__["PREFIX"] = prefix[:-1] + b"\xff"  # a layout gone wrong
    fields = outputs.marker_array(outs[1], model.anatomy)
    assert writer.write(fields) == rosbags_bytes(fields, store)
    assert writer.mismatches == 1 and not writer.enabled
    assert writer.write(fields) == rosbags_bytes(fields, store) and writer.slow == 1


def test_the_rim_is_computed_once_and_handed_out_as_new_points(run):
    model, outs = run
    a = outputs.marker_array(outs[0], model.anatomy)
    b = outputs.marker_array(outs[0], model.anatomy)
    assert a == b and a["markers"][0]["points"] is not b["markers"][0]["points"]
    a["markers"][0]["points"][0]["x"] = 99.0  # a caller's change stays in its own dict
    assert outputs.marker_array(outs[0], model.anatomy) == b
