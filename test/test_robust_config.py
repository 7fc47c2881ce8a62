"""Configuration errors and safety settings of stability_node.

* A bad configuration (malformed YAML, wrong types, out-of-range values, an impossible anatomy)
  stops the ``stability_node`` executable at start with exit code 2 and one message naming the
  field, never a traceback. The executables run as child processes, all at once.
* ``lock_stability_settings`` (read-only, from the parameters file) makes ``threshold_deg`` and
  ``hysteresis_deg`` read-only: a run-time change is refused with a reason and changes nothing.
"""

from __future__ import annotations

import math
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from ros_support import child_env
from shoulder_ros import outputs
from shoulder_ros.node.params import LOCK_PARAM, LOCKABLE, PARAMS, is_read_only
from node_harness import T0_NS, joint_state, reference, start, sweep

REPO = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent
CONFIG = REPO / 'config'
MS = 1_000_000


def _anatomy(**edits) -> dict:
    """The default anatomy with ``edits`` applied: dotted path -> new value."""
    data = yaml.safe_load((CONFIG / 'anatomy_default.yaml').read_text())
    for path, value in edits.items():
        node = data
        keys = path.split('.')
        for k in keys[:-1]:
            node = node[k]
        if value is None:
            del node[keys[-1]]
        else:
            node[keys[-1]] = value
    return data


def _model_file(tmp_path, name, text=None, anatomy=None, **section_edits) -> Path:
    """A model file like config/model.yaml naming an anatomy file (edited) in ``tmp_path``."""
    folder = tmp_path / name
    folder.mkdir()
    if text is None:
        data = yaml.safe_load((CONFIG / 'model.yaml').read_text())
        anatomy_path = folder / 'anatomy.yaml'
        anatomy_path.write_text(yaml.safe_dump(anatomy if anatomy is not None else _anatomy()))
        data['anatomy'] = str(anatomy_path)
        for path, value in section_edits.items():
            section, key = path.split('.')
            data.setdefault(section, {})[key] = value
        text = yaml.safe_dump(data)
    path = folder / 'model.yaml'
    path.write_text(text)
    return path


def _params_file(tmp_path, name, text) -> Path:
    path = tmp_path / f'{name}.yaml'
    path.write_text(text)
    return path


def _alias_bomb(path) -> Path:
    """A model file whose gravity direction expands to 10^9 leaves (it made the node run for minutes,
    reach 9.5 GB, ignore SIGTERM and end with rcutils_char_array_vsprintf failed)."""
    lines = ['schema: shoulder_ros.model/1', f'anatomy: {CONFIG / "anatomy_default.yaml"}', 'description:',
             '  a0: &a0 [' + ', '.join(['"lol"'] * 10) + ']']
    lines += [f'  a{i}: &a{i} [' + ', '.join([f'*a{i - 1}'] * 10) + ']' for i in range(1, 9)]
    path.write_text('\n'.join(lines + ['gravity:', '  direction: *a8']) + '\n')
    return path


def test_a_model_file_of_nested_aliases_stops_the_node_quickly_with_its_fatal_line(tmp_path):
    t0 = time.monotonic()
    proc = subprocess.run([str(BIN / 'stability_node'), '--ros-args', '-p',
                           f'model_config:={_alias_bomb(tmp_path / "bomb.yaml")}'],
                          capture_output=True, text=True, timeout=120, env=child_env(), stdin=subprocess.DEVNULL)
    elapsed = time.monotonic() - t0
    text = proc.stdout + proc.stderr
    fatal = [line for line in text.splitlines() if 'cannot start:' in line]
    assert proc.returncode == 2 and len(fatal) == 1 and 'expands to more than' in fatal[0], text[-2000:]
    assert len(text) < 2000 and 'vsprintf' not in text
    assert elapsed < 60.0, elapsed  # node start-up (imports) included; the refusal itself takes milliseconds
    # a 3 MB value quoted in an error: a FATAL line of a few hundred characters
    big = tmp_path / 'big.yaml'
    big.write_text('schema: "' + 'x' * 3_000_000 + '"\nanatomy: anatomy.yaml\n')
    proc = subprocess.run([str(BIN / 'stability_node'), '--ros-args', '-p', f'model_config:={big}'],
                          capture_output=True, text=True, timeout=120, env=child_env(), stdin=subprocess.DEVNULL)
    text = proc.stdout + proc.stderr
    fatal = [line for line in text.splitlines() if 'cannot start:' in line]
    assert proc.returncode == 2 and len(fatal) == 1 and "schema (in " in fatal[0] and len(text) < 2000, text[:2000]


def _cases(tmp_path):
    """(id, ros arguments, regular expression the log must match)."""
    head = yaml.safe_load((CONFIG / 'anatomy_default.yaml').read_text())['humeral_head']
    R = yaml.safe_load((CONFIG / 'anatomy_default.yaml').read_text())['scapula']['R_thorax_scapula_rest']
    model = lambda name, **kw: ['-p', f'model_config:={_model_file(tmp_path, name, **kw)}']  # noqa: E731
    params = lambda name, text: ['--params-file', str(_params_file(tmp_path, name, text))]  # noqa: E731
    node = '/**:\n  ros__parameters:\n'
    return [
        ('model file not YAML', model('bad_yaml', text='stability: {threshold_deg: [1, 2\n'),
         r'model.yaml is not valid YAML'),
        ('model file not a mapping', model('list', text='- 1\n- 2\n'), r'model.yaml must hold a mapping'),
        ('wrong schema', model('schema', text='schema: other/9\nanatomy: x.yaml\n'), r'schema .*must be'),
        ('wrong type in the model file', model('type', **{'stability.threshold_deg': 'five'}),
         r'threshold_deg \(in .*model.yaml\) must be a number'),
        ('out of range in the model file', model('range', **{'stability.hysteresis_deg': 90.0}),
         r'hysteresis_deg \(in .*model.yaml\) must be <= 45'),
        ('unknown key in the model file', model('unknown', **{'stability.threshhold_deg': 1.0}),
         r'unknown key\(s\) stability\.threshhold_deg'),
        ('missing model file', ['-p', f'model_config:={tmp_path / "nowhere" / "model.yaml"}'],
         r'cannot read .*nowhere/model.yaml'),
        ('anatomy with a zero PCSA', model('pcsa', anatomy=_anatomy(**{'muscles.SS.pcsa_m2': 0.0})),
         r'muscles\.SS\.pcsa_m2 \(in .*anatomy.yaml\) must be > 0'),
        ('anatomy with a negative PCSA', model('pcsa_neg', anatomy=_anatomy(**{'muscles.AD.pcsa_m2': -1e-3})),
         r'muscles\.AD\.pcsa_m2 .*must be > 0'),
        ('non-orthonormal rotation', model('rotation', anatomy=_anatomy(
            **{'scapula.R_thorax_scapula_rest': [[1.1 * x for x in row] for row in R]})),
         r'scapula\.R_thorax_scapula_rest .*must be orthonormal'),
        ('reflection instead of a rotation', model('reflection', anatomy=_anatomy(
            **{'scapula.R_thorax_scapula_rest': [[-x for x in row] for row in R]})),
         r'scapula\.R_thorax_scapula_rest .*proper rotation'),
        ('insertion at the sphere centre', model('centre', anatomy=_anatomy(
            **{'muscles.IS.insertion_m': head['centre_m']})),
         r'muscles\.IS\.insertion_m .*lies at the humeral-head sphere centre'),
        ('origin inside the head sphere', model('origin', anatomy=_anatomy(
            **{'muscles.SC.origin_m': [0.0, 0.0, 0.01]})),
         r'muscles\.SC\.origin_m .*lies within reach of the humeral-head sphere'),
        ('anatomy missing a muscle', model('missing', anatomy=_anatomy(**{'muscles.PD': None})),
         r'muscles\.PD .*is missing'),
        ('anatomy with a NaN coordinate', model('nan', anatomy=_anatomy(
            **{'muscles.MD.origin_m': [float('nan'), 0.03, 0.02]})),
         r'muscles\.MD\.origin_m\[0\] .*must be finite'),
        ('params file not YAML', params('params_bad', node + '    threshold_deg: [1.0\n'),
         r'parse params file'),
        ('missing params file', ['--params-file', str(tmp_path / 'none.yaml')], r'params file'),
        ('integer for a double in the params file', params('int', node + '    threshold_deg: 3\n'),
         r'threshold_deg'),
        ('double for an integer in the params file', params('dbl', node + '    queue_depth: 2.5\n'),
         r'queue_depth'),
        ('string for the lock', params('lock', node + '    lock_stability_settings: "yes"\n'),
         r'lock_stability_settings'),
        ('out of range in the params file', params('range', node + '    threshold_deg: 120.0\n'),
         r'threshold_deg'),
        ('wrench point out of range', params('point', node + '    wrench_point: [0.0, -5.0, 0.0]\n'),
         r'wrench_point must lie within'),
        ('out of range on the command line', ['-p', 'hysteresis_deg:=-1.0'], r'hysteresis_deg'),
        ('NaN on the command line', ['-p', 'body_mass_kg:=.nan'], r'body_mass_kg'),
        ('model file of nested aliases', ['-p', f'model_config:={_alias_bomb(tmp_path / "bomb.yaml")}'],
         r'bomb\.yaml expands to more than 200000 values'),
        ('undeclared parameter in the params file', params('typo', node + '    thresold_deg: 1.0\n'),
         r"unknown stability_node parameter\(s\) 'thresold_deg': not declared"),
        ('undeclared parameter on the command line', ['-p', 'queue_dept:=10'],
         r"unknown stability_node parameter\(s\) 'queue_dept'"),
    ]


def test_a_bad_configuration_stops_the_node_at_start_naming_the_field(tmp_path):
    cases = _cases(tmp_path)
    codes = []
    batch = 4  # a few node processes at a time: two cores, and each start loads numpy, scipy, rclpy
    for first in range(0, len(cases), batch):
        procs = []
        try:
            for k in range(first, min(first + batch, len(cases))):
                log = open(tmp_path / f'case{k}.log', 'w')  # noqa: SIM115
                procs.append((log, subprocess.Popen([str(BIN / 'stability_node'), '--ros-args', *cases[k][1]],
                                                    stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                                    env=child_env())))
            for _, p in procs:
                try:
                    codes.append(p.wait(120))
                except subprocess.TimeoutExpired:
                    codes.append('timeout')
        finally:
            for log, p in procs:
                if p.poll() is None:
                    p.kill()
                    p.wait()
                log.close()
    failures = []
    for k, ((name, _, pattern), code) in enumerate(zip(cases, codes)):
        text = (tmp_path / f'case{k}.log').read_text()
        fatal = [line for line in text.splitlines() if 'cannot start:' in line]
        if code != 2 or 'Traceback' in text or len(fatal) != 1 or not re.search(pattern, fatal[0]):
            failures.append((name, code, text[-600:]))
    assert not failures, failures


# -- locking the warning settings -----------------------------------------------------------------
def make_node(ros_context, **overrides):
    from rclpy.parameter import Parameter

    from shoulder_ros.node.stability_node import StabilityNode

    return StabilityNode(context=ros_context,
                         parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])


def test_the_lock_is_a_read_only_node_parameter_off_by_default():
    assert not is_read_only('threshold_deg', False) and not is_read_only('hysteresis_deg', False)
    assert all(is_read_only(n, True) for n in LOCKABLE) and is_read_only(LOCK_PARAM, False)
    # it locks exactly the warning settings: every other changeable parameter stays changeable
    assert {p.name for p in PARAMS if not p.read_only and is_read_only(p.name, True)} == set(LOCKABLE)
    text = (CONFIG / 'stability_node.yaml').read_text()
    assert re.search(rf'^    {LOCK_PARAM}: false', text, re.M)


def test_locked_threshold_and_hysteresis_refuse_changes_and_keep_their_values(executor, ros_context, spin_until):
    from rclpy.parameter import Parameter

    node, _, pub, col = start(executor, ros_context, spin_until, {LOCK_PARAM: True, 'threshold_deg': 3.0,
                                                                   'hysteresis_deg': 1.5, 'preset': 'paper'})
    for name in LOCKABLE:
        d = node.describe_parameter(name)
        assert d.read_only and f'Locked read-only by {LOCK_PARAM}' in d.description
    assert node.describe_parameter(LOCK_PARAM).read_only
    before = (node.settings, node.stream.monitor.threshold, node.stream.monitor.hysteresis)
    assert before[1] == pytest.approx(math.radians(3.0)) and before[2] == pytest.approx(math.radians(1.5))
    for params in ([Parameter('threshold_deg', value=-10.0)], [Parameter('hysteresis_deg', value=0.0)],
                   [Parameter('threshold_deg', value=3.0)],  # even the value it has
                   [Parameter(LOCK_PARAM, value=False)]):
        (res,) = node.set_parameters(params)
        assert not res.successful and 'read-only' in res.reason and params[0].name in res.reason
    res = node.set_parameters_atomically([Parameter('hand_load_kg', value=4.0), Parameter('threshold_deg', value=0.0)])
    assert not res.successful and 'threshold_deg' in res.reason
    assert (node.settings, node.stream.monitor.threshold, node.stream.monitor.hysteresis) == before
    assert node.get_parameter('threshold_deg').value == 3.0 and node.get_parameter('hand_load_kg').value == 0.0
    # the other run-time parameters still change
    assert node.set_parameters([Parameter('hand_load_kg', value=1.0)])[0].successful
    assert node.settings.hand_load_kg == 1.0 and node.settings.threshold_deg == 3.0
    # and the locked threshold is the one the published state follows
    publish = [joint_state(T0_NS + k * 10 * MS, [0.1, math.radians(60.0), -0.2]) for k in range(3)]
    for m in publish:
        pub.publish(m)
    assert spin_until(executor, lambda: col.all_have(3), 10.0)
    est = col.msgs[outputs.STABILITY_TOPIC][-1]
    assert est.state == (2 if math.degrees(est.anterior_margin) < 3.0 else 1)


LOCKED_PARAMS = '''/**:
  ros__parameters:
    preset: paper
    lock_stability_settings: true
    threshold_deg: -4.0
    hysteresis_deg: 3.0
    marker_rate_hz: 0.0
'''


def test_a_parameters_file_locks_them_against_ros2_param_set(executor, ros_context, spin_until, tmp_path):
    """The console script started with a parameters file that sets the lock; changes through the
    parameter services (what ros2 param set / ros2 param load call) are refused."""
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    ns = f'/locked{int(time.time() * 1000) % 100000}'
    params = _params_file(tmp_path, 'locked', LOCKED_PARAMS)
    log = open(tmp_path / 'node.log', 'w')  # noqa: SIM115
    proc = subprocess.Popen([str(BIN / 'stability_node'), '--ros-args', '-r', f'__ns:={ns}', '--params-file',
                             str(params)], stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                            env=child_env())
    try:
        client_node = Node('param_client', namespace=ns, context=ros_context)
        executor.add_node(client_node)
        client = AsyncParameterClient(client_node, f'{ns}/stability_node')
        assert client.wait_for_services(timeout_sec=60.0), (tmp_path / 'node.log').read_text()
        future = client.describe_parameters(['threshold_deg', 'hysteresis_deg', LOCK_PARAM, 'hand_load_kg'])
        assert spin_until(executor, future.done, 10.0)
        assert [d.read_only for d in future.result().descriptors] == [True, True, True, False]
        future = client.set_parameters([Parameter('threshold_deg', value=10.0), Parameter('hand_load_kg', value=2.0)])
        assert spin_until(executor, future.done, 10.0)
        locked, free = future.result().results
        assert not locked.successful and 'read-only' in locked.reason and free.successful
        future = client.set_parameters_atomically([Parameter('hysteresis_deg', value=0.5),
                                                   Parameter('marker_rate_hz', value=5.0)])
        assert spin_until(executor, future.done, 10.0)
        assert not future.result().result.successful
        future = client.get_parameters(['threshold_deg', 'hysteresis_deg', 'hand_load_kg', 'marker_rate_hz'])
        assert spin_until(executor, future.done, 10.0)
        assert [v.double_value for v in future.result().values] == [-4.0, 3.0, 2.0, 0.0]
    finally:
        if proc.poll() is None:
            proc.send_signal(2)  # SIGINT
        code = proc.wait(30)
        log.close()
    text = (tmp_path / 'node.log').read_text()
    assert code == 0, text
    assert 'unstable when anterior margin below -4 deg (hysteresis 3 deg, locked)' in text, text


def test_out_of_range_changes_while_streaming_are_refused_and_change_no_output(executor, ros_context, spin_until):
    from rclpy.parameter import Parameter

    node, _, pub, col = start(executor, ros_context, spin_until)
    q = sweep(40, 20.0, 80.0)
    samples = [(T0_NS + k * 10 * MS, q[k], None, None) for k in range(40)]
    refused = [('threshold_deg', 120.0), ('threshold_deg', float('nan')), ('hysteresis_deg', -1.0),
               ('hysteresis_deg', float('inf')), ('hand_load_kg', 500.0), ('load_timeout_s', -1.0),
               ('wrench_point', [0.0, -3.0, 0.0]), ('marker_rate_hz', 1e6), ('stale_timeout_s', 0.0)]
    for k, (s, qq, _, _) in enumerate(samples):
        pub.publish(joint_state(s, qq))
        if k % 4 == 0:  # a refused change between samples, as from ros2 param set
            name, value = refused[(k // 4) % len(refused)]
            (res,) = node.set_parameters([Parameter(name, value=value)])
            assert not res.successful and name in res.reason, (name, value, res.reason)
        spin_until(executor, lambda: node.stream.stats.received == k + 1, 5.0)
    assert spin_until(executor, lambda: col.all_have(40), 10.0)
    _, ref = reference(samples)
    est = col.msgs[outputs.STABILITY_TOPIC]
    assert [m.state for m in est] == [int(o.result.state) for o in ref]
    np.testing.assert_array_equal([m.muscle_forces for m in est], [o.result.muscle_forces for o in ref])
