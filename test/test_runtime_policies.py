"""What the node and ``bag process`` share through :mod:`shoulder_ros.runtime`.

* the bounds of the model settings, declared once (``model.config.BOUNDS``): what
  ``Settings.validated`` checks and what the parameter table shows;
* the model built once from a set of parameter values, by the node as by ``bag process``;
* the messages for unknown parameters;
* the marker schedule on the sample stamps (live markers and those of ``bag process`` mark the
  same samples) and the diagnostics status.

The node tests run a real StabilityNode over DDS (``ros_context``); the bag test writes and
processes a real bag.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from shoulder_ros import codec, outputs
from shoulder_ros.model import ShoulderModel
from shoulder_ros.model.config import BOUNDS, Settings
from shoulder_ros.model.stream import StabilityStream
from shoulder_ros.model.validation import ConfigError
from shoulder_ros.runtime import (DOUBLE, INTEGER, PARAMS, PARAMS_BY_NAME, MarkerSchedule, check_parameters,
                                  diagnostics_status, model_from_parameters, model_overrides,
                                  undeclared_change_message, unknown_parameters_error)

MS = 1_000_000
T0 = 1_700_000_000 * 1_000_000_000


# -- the bounds of the settings -------------------------------------------------------------------
def test_every_numeric_setting_has_its_bounds_declared_once():
    numeric = {f.name for f in dataclasses.fields(Settings) if f.type in ('float', 'float | None', 'int')}
    assert numeric == set(BOUNDS)


@pytest.mark.parametrize('name', sorted(BOUNDS))
def test_settings_validated_checks_each_bound_at_its_edges(name):
    b = BOUNDS[name]
    # capacity_hysteresis must also stay below capacity_threshold (1 by default)
    base = Settings(capacity_threshold=5.0) if name == 'capacity_hysteresis' else Settings()
    eps = 1 if b.integer else 1e-6 * max(1.0, abs(b.maximum))
    assert getattr(base.with_overrides(**{name: b.maximum}), name) == b.maximum
    if b.strict_min:
        with pytest.raises(ConfigError, match=rf'^{name} \(in overrides\) must be > '):
            base.with_overrides(**{name: b.minimum})
    else:
        assert getattr(base.with_overrides(**{name: b.minimum}), name) == b.minimum
    for bad in (b.minimum - eps, b.maximum + eps):
        with pytest.raises(ConfigError, match=rf'^{name} \(in overrides\) must'):
            base.with_overrides(**{name: bad})


def test_out_of_bounds_messages_are_unchanged():
    cases = [({'body_mass_kg': 0.5}, 'body_mass_kg (in overrides) must be >= 1, got 0.5'),
             ({'cutoff_hz': 0.0}, 'cutoff_hz (in overrides) must be > 0, got 0.0'),
             ({'region_sides': 3}, 'region_sides (in overrides) must be an integer from 4 to 256, got 3'),
             ({'capacity_threshold': 3.0, 'capacity_hysteresis': 1.5},
              'capacity_hysteresis (in overrides) must be <= 1, got 1.5')]
    for overrides, message in cases:
        with pytest.raises(ConfigError) as err:
            Settings().with_overrides(**overrides)
        assert str(err.value) == message


def test_parameter_ranges_units_and_types_come_from_the_bounds():
    bounded = [p for p in PARAMS if p.setting in BOUNDS]
    assert {p.setting for p in bounded} == set(BOUNDS)
    for spec in bounded:
        b = BOUNDS[spec.setting]
        assert spec.type == (INTEGER if b.integer else DOUBLE), spec.name
        assert spec.range == ((b.minimum, b.maximum) if b.ranged else None), spec.name
        assert (spec.strict_min, spec.unit) == (b.strict_min, b.unit), spec.name
    # a bound that depends on another setting is not shown as a fixed range
    assert PARAMS_BY_NAME['capacity_hysteresis'].range is None
    # and the parameter check refuses what the settings refuse, with the parameter's name
    with pytest.raises(ConfigError, match=r'^body_mass_kg \(in parameters\) must be >= 1, got 0.5'):
        check_parameters({'body_mass_kg': 0.5})


# -- the model from a set of parameter values ----------------------------------------------------
def test_model_overrides_are_the_given_settings_in_table_order():
    values = check_parameters({'hand_load_kg': 1.5, 'gravity_direction': [0.0, -2.0, 0.0], 'sex': 'female',
                               'queue_depth': 10})
    overrides = model_overrides(values)
    assert list(overrides) == ['sex', 'gravity_direction', 'hand_load_kg']
    assert overrides['gravity_direction'] == (0.0, -2.0, 0.0)


def test_settings_valid_only_together_build_one_model():
    # the default preset judges the capacity with the force-length factors on; the margin
    # measure needs them off: two overrides that are valid only together
    params = {'stability_measure': 'margin', 'muscle_force_length': False}
    s = model_from_parameters(params).settings
    assert (s.stability_measure, s.muscle_force_length) == ('margin', False)
    with pytest.raises(ConfigError, match='muscle_force_length .* acts on the capacity measure only'):
        model_from_parameters({'stability_measure': 'margin'})


# -- the unknown-parameter messages -----------------------------------------------------------------
def test_unknown_parameter_messages():
    with pytest.raises(ConfigError) as err:
        check_parameters({'thresold_deg': 1.0, 'use_sim_time': True, '': 1})
    assert str(err.value) == str(unknown_parameters_error(['thresold_deg', '']))
    assert str(err.value).startswith("unknown stability_node parameter(s) 'thresold_deg', '': not declared by "
                                     "the node; declared: joint_names, ")
    assert undeclared_change_message(['x']) == ("undeclared parameter(s) 'x': stability_node accepts only the "
                                                "parameters it declares (stability_node --help)")


# -- the marker schedule ------------------------------------------------------------------------
def grid_of_next_markers(stamps, rate_hz):
    """The marked stamps by the grid ``bag process`` used before the schedule was shared (forward stamps)."""
    period = int(round(1e9 / rate_hz))
    marked, nxt = [], None
    for s in stamps:
        if nxt is None or s >= nxt:
            marked.append(s)
            nxt = s + period if nxt is None else nxt + period
            if nxt <= s:
                nxt = s + period
    return marked


def marked(schedule, stamps):
    out = []
    for s in stamps:
        if schedule.due(s):
            schedule.taken(s)
            out.append(s)
    return out


def test_marker_schedule_keeps_the_rate_on_the_stamp_grid():
    stamps = [T0 + k * 10 * MS for k in range(1000)]  # 10 s at 100 Hz
    got = marked(MarkerSchedule(30.0), stamps)
    assert [(s - T0) // MS for s in got[:7]] == [0, 40, 70, 100, 140, 170, 200]
    assert len(got) == 300  # 30 Hz on average, not 100 / ceil(100 / 30) = 25 Hz
    assert marked(MarkerSchedule(0.0), stamps) == []
    assert marked(MarkerSchedule(1000.0), stamps) == stamps


def test_marker_schedule_matches_the_previous_bag_grid_on_forward_stamps():
    rng = np.random.default_rng(7)
    for rate in (1.0, 7.0, 30.0, 250.0):
        steps = rng.integers(1, 20 * MS, 3000)
        steps[rng.integers(0, 3000, 20)] += rng.integers(0, 3_000 * MS, 20)  # gaps
        stamps = (T0 + np.cumsum(steps)).tolist()
        assert marked(MarkerSchedule(rate), stamps) == grid_of_next_markers(stamps, rate), rate


def test_marker_schedule_gaps_new_timelines_rate_changes_and_reset():
    period = 100 * MS
    m = MarkerSchedule(10.0)
    assert marked(m, [T0, T0 + 50 * MS, T0 + 100 * MS]) == [T0, T0 + 100 * MS]
    # a gap: the grid restarts at the sample after it
    assert marked(m, [T0 + 5_000 * MS, T0 + 5_050 * MS, T0 + 5_100 * MS]) == [T0 + 5_000 * MS, T0 + 5_100 * MS]
    # the stamps go back (a new timeline of the stream): marked at once, then on a new grid
    back = [T0 + 1_000 * MS + k * 25 * MS for k in range(9)]
    assert marked(m, back) == [back[0], back[4], back[8]]
    # a marker that could not be published is due again at the next sample
    assert m.due(back[8] + period) and m.due(back[8] + period + 1)
    # a new rate goes on from the last marker with the new period
    m.set_rate(2.0)
    assert not m.due(back[8] + period) and m.due(back[8] + 500 * MS)
    m.set_rate(0.0)
    assert not m.due(back[8] + 10 * period)
    m.set_rate(10.0)
    m.reset()
    assert m.due(back[0])


# -- the diagnostics status ----------------------------------------------------------------------
def _values(arr):
    (status,) = arr['status']
    return status, {kv['key']: kv['value'] for kv in status['values']}


def test_diagnostics_status_of_the_node_and_of_bag_process():
    stream = StabilityStream(ShoulderModel.from_config(preset='paper'))
    for k in range(5):
        stream.process(T0 + k * 10 * MS, list(stream.joint_names), [0.1, math.radians(40 + k), -0.2], [])
    last = T0 + 40 * MS
    common = dict(name='/stability_node: glenohumeral stability', now_ns=last + 200 * MS, last_input_ns=last,
                  stale_timeout_ns=1_000 * MS, published=5, markers_published=2)
    bag_status, bag = _values(diagnostics_status(stream, last + 200 * MS, **common, source='bag process x.mcap'))
    node_status, node = _values(diagnostics_status(stream, 123, **common, stability_on=False, output_errors=0,
                                                   queue_depth=2000,
                                                   aux_received={'hand_load': 3, 'interaction_wrench': 4}))
    tail = ['published_samples', 'markers_published', 'last_input_age_s', 'hand_load_default_kg', 'pauses',
            'expected_samples']
    assert list(bag)[-7:] == tail + ['source']
    assert list(node)[-10:] == ['published_samples', 'output_errors', 'markers_published', 'queue_depth',
                                'last_input_age_s', 'hand_load_received', 'interaction_wrench_received',
                                'hand_load_default_kg', 'pauses', 'expected_samples']
    assert bag['last_input_age_s'] == node['last_input_age_s'] == '0.200'
    assert (bag['published_samples'], bag['markers_published'], bag['expected_samples']) == ('5', '2', '5')
    assert node['stability_topic'].startswith('off') and bag['stability_topic'] == 'on'
    assert bag_status['level'] == node_status['level'] != outputs.STALE
    stale = {**common, 'now_ns': last + 1_001 * MS}
    assert _values(diagnostics_status(stream, 0, **stale))[0]['level'] == outputs.STALE
    status, values = _values(diagnostics_status(stream, 0, **{**common, 'last_input_ns': None}))
    assert status['level'] == outputs.STALE and values['last_input_age_s'] == 'never'


# -- the node -------------------------------------------------------------------------------------
def _node(ros_context, **overrides):
    from rclpy.parameter import Parameter

    from shoulder_ros.node.stability_node import StabilityNode

    return StabilityNode(context=ros_context, parameter_overrides=[Parameter(k, value=v)
                                                                   for k, v in overrides.items()])


def test_the_node_builds_its_model_once_and_declares_its_settings(ros_context, monkeypatch):
    builds = []
    real = ShoulderModel.from_config.__func__

    def counted(cls, *args, **kwargs):
        builds.append(kwargs)
        return real(cls, *args, **kwargs)

    monkeypatch.setattr(ShoulderModel, 'from_config', classmethod(counted))
    given = {'sex': 'female', 'geometry_scale': 1.1, 'body_mass_kg': 60.0, 'stability_measure': 'margin',
             'muscle_force_length': False, 'hand_load_kg': 1.0}
    node = _node(ros_context, **given)
    try:
        assert len(builds) == 1  # was one per model parameter given, plus one
        want = model_from_parameters(given).settings
        assert node.settings == want
        for spec in PARAMS:
            if spec.setting:
                v = node.get_parameter(spec.name).value
                assert (list(v) == list(getattr(want, spec.setting))) if spec.type == 'double[]' \
                    else v == getattr(want, spec.setting), spec.name
        # the values that depend on others: the female de Leva arm, the scaled head
        assert want.arm_length_m == ShoulderModel.from_config(sex='female').settings.arm_length_m
        assert want.head_radius_m == pytest.approx(1.1 * ShoulderModel.from_config().settings.head_radius_m)
    finally:
        node.destroy_node()


def test_the_node_refuses_unknown_parameters_with_the_runtime_messages(ros_context):
    from rclpy.exceptions import ParameterNotDeclaredException
    from rclpy.parameter import Parameter

    with pytest.raises(ConfigError) as err:
        _node(ros_context, thresold_deg=1.0)
    assert str(err.value) == str(unknown_parameters_error(['thresold_deg']))
    node = _node(ros_context)
    try:
        with pytest.raises(ParameterNotDeclaredException) as refused:
            node.set_parameters([Parameter('x', value=1.0)])
        assert str(refused.value) == undeclared_change_message(['x'])
        assert not node.has_parameter('x')
    finally:
        node.destroy_node()


def _samples():
    """(stamp, q): 0.6 s at 100 Hz, a 0.35 s gap, 0.4 s at 250 Hz with jitter."""
    rng = np.random.default_rng(3)
    stamps = [T0 + k * 10 * MS for k in range(60)]
    stamps += [stamps[-1] + 350 * MS + k * 4 * MS + int(rng.integers(0, MS)) for k in range(100)]
    q = [[0.1, math.radians(30.0 + 20.0 * k / len(stamps)), -0.2] for k in range(len(stamps))]
    return stamps, q


def test_node_markers_follow_the_sample_stamps_as_bag_process_does(executor, ros_context, spin_until, tmp_path):
    from node_harness import joint_state, stamp_of, start
    from test_bag_process import JS, read_bag, write_bag

    from shoulder_ros.bag import ProcessOptions, process_bag

    rate = 20.0
    stamps, q = _samples()
    expected = marked(MarkerSchedule(rate), stamps)
    assert 15 <= len(expected) <= 25

    node, _, pub, col = start(executor, ros_context, spin_until, {'marker_rate_hz': rate})
    for s, qk in zip(stamps, q):  # a burst: far faster than the stamps, so a wall clock would mark fewer
        pub.publish(joint_state(s, qk))
    assert spin_until(executor, lambda: col.all_have(len(stamps)), 30.0)
    spin_until(executor, lambda: False, 0.2)
    live = [stamp_of(m.markers[0]) for m in col.msgs[outputs.MARKERS_TOPIC]]
    assert live == expected

    records = [('/joint_states', JS, s + 2 * MS, {'header': {'stamp': {'sec': s // 1_000_000_000,
                                                                      'nanosec': s % 1_000_000_000},
                                                            'frame_id': ''},
                                                 'name': list(node.stream.joint_names),
                                                 'position': qk, 'velocity': []})
               for s, qk in zip(stamps, q)]
    bag = write_bag(tmp_path / 'in', records)
    for batch in (False, True):
        out = tmp_path / f'out{batch}'
        process_bag(bag, out, ProcessOptions(batch=batch, parameters={'marker_rate_hz': rate}))
        arrays = [codec.deserialize(raw, outputs.MARKERS_TYPE) for _, raw in read_bag(out)['/glenohumeral/markers']]
        offline = [a.markers[0].header.stamp.sec * 1_000_000_000 + a.markers[0].header.stamp.nanosec for a in arrays]
        assert offline == expected, batch
