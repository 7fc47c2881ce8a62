"""stability_node under hostile input, over real DDS: every bad sample rejected and counted per
reason in /diagnostics, nothing non-finite published, logs throttled, and the next good sample
processed exactly as in a run without the bad ones.

(test_node.py covers the basic rejections, zero stamps and stamp gaps; this adds the rest.)
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time

import numpy as np

from ros_support import child_env
from shoulder_ros import outputs
from shoulder_ros.model.stream import RESYNC_SAMPLES
from node_harness import (JOINTS, PER_SAMPLE_TOPICS, T0_NS, compare_fields, finite_leaves, joint_state, qos,
                          reference, stamp_of, start, sweep)

MS = 1_000_000
FQN = '/stability_node'
NAN, INF = float('nan'), float('inf')


def raw_joint_state(sec, nanosec, names, position, velocity=()):
    """A JointState with any stamp (negative seconds too) and any arrays."""
    from sensor_msgs.msg import JointState

    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = int(sec), int(nanosec)
    msg.name = list(names)
    msg.position = [float(x) for x in position]
    msg.velocity = [float(x) for x in velocity]
    return msg


def at(stamp_ns, names, position, velocity=()):
    return raw_joint_state(*divmod(int(stamp_ns), 1_000_000_000), names, position, velocity)


def rosout_counter(node, node_name='stability_node'):
    """Lines logged by ``node_name`` (its /rosout messages), as a list of (level, text)."""
    from rcl_interfaces.msg import Log

    lines = []
    node.create_subscription(Log, '/rosout', lambda m: lines.append((m.level, m.msg)) if m.name == node_name
                             else None, qos(5000))
    return lines


#: every kind of bad JointState, built for a stamp ``s`` (ns) between two good samples whose
#: previous good stamp is ``prev``; (name, expected reason, message)
def hostile_samples(s, prev, q):
    q = list(q)
    return [
        ('nan position', 'non_finite', at(s, JOINTS, [q[0], NAN, q[2]])),
        ('inf position', 'non_finite', at(s, JOINTS, [INF, q[1], q[2]])),
        ('-inf position', 'non_finite', at(s, JOINTS, [q[0], q[1], -INF])),
        ('nan velocity', 'non_finite', at(s, JOINTS, q, [0.0, NAN, 0.0])),
        ('inf velocity', 'non_finite', at(s, JOINTS, q, [INF, 0.0, 0.0])),
        ('fewer positions than names', 'length_mismatch', at(s, JOINTS, q[:2])),
        ('more positions than names', 'length_mismatch', at(s, JOINTS, q + [0.3])),
        ('velocity of another length', 'length_mismatch', at(s, JOINTS, q, [0.0, 0.0])),
        ('missing joint', 'missing_joint', at(s, [JOINTS[0], JOINTS[2]], [q[0], q[2]])),
        ('other joints only', 'missing_joint', at(s, ['elbow', 'wrist', 'hip'], q)),
        ('angle joint twice', 'duplicate_joint', at(s, JOINTS + [JOINTS[1]], q + [q[1] + 0.5])),
        ('empty arrays', 'empty', at(s, [], [])),
        ('names without positions', 'empty', at(s, JOINTS, [])),
        ('positions without names', 'empty', at(s, [], q)),
        ('duplicated stamp', 'duplicate_stamp', at(prev, JOINTS, q)),
        ('out-of-order stamp', 'out_of_order', at(prev - 7 * MS, JOINTS, q)),
        ('negative stamp', 'out_of_order', raw_joint_state(-5, 0, JOINTS, q)),
        ('most negative stamp', 'out_of_order', raw_joint_state(-(2**31), 999_999_999, JOINTS, q)),
    ]


def test_every_kind_of_bad_sample_is_counted_and_the_good_ones_equal_a_clean_run(executor, ros_context,
                                                                                  spin_until):
    kinds = hostile_samples(0, 0, [0.0, 0.0, 0.0])
    n = len(kinds) + 1
    q = sweep(n, 20.0, 70.0)
    good = [(T0_NS + k * 10 * MS, q[k], None, None) for k in range(n)]
    node, _, pub, col = start(executor, ros_context, spin_until)
    expected = {}
    sequence = [joint_state(*good[0][:2])]
    for k, (name, reason, _) in enumerate(kinds, start=1):
        # the k-th kind between good samples k-1 and k, stamped half-way (or as the kind says)
        bad = hostile_samples(good[k - 1][0] + 5 * MS, good[k - 1][0], q[k])[k - 1]
        assert bad[0] == name
        sequence += [bad[2], joint_state(*good[k][:2])]
        expected[reason] = expected.get(reason, 0) + 1
    for msg in sequence:
        pub.publish(msg)
    assert spin_until(executor, lambda: node.stream.stats.received == len(sequence), 20.0)
    assert spin_until(executor, lambda: col.all_have(n), 10.0), {t: col.count(t) for t in PER_SAMPLE_TOPICS}
    diag = col.fresh_diagnostics(executor, spin_until, FQN)
    got = {r: int(diag[f'rejected_{r}']) for r in expected}
    assert got == expected
    assert int(diag['rejected']) == len(kinds) and int(diag['processed']) == n
    assert int(diag['received']) == int(diag['processed']) + int(diag['rejected'])
    assert diag['_level'] == 1 and int(diag['estimator_restarts']) == 0
    spin_until(executor, lambda: False, 0.3)
    assert all(col.count(t) == n for t in PER_SAMPLE_TOPICS)  # no bad sample was published
    for topic in PER_SAMPLE_TOPICS:
        assert all(finite_leaves(m) for m in col.msgs[topic]), topic
    # every good sample, including each one right after a bad one, as in a clean run
    stream, ref = reference(good)
    for k, out in enumerate(ref):
        for topic, _, fields in outputs.sample_messages(out, 'glenoid', stream.model.settings.load_sharing_mode,
                                                        stream.model):
            compare_fields(col.msgs[topic][k], fields, skip=('compute_time',))


def test_far_outside_the_physiological_range_and_ignored_garbage_are_processed(executor, ros_context,
                                                                               spin_until):
    """Finite angles of any size are a pose (wrapped); garbage in joints the node does not use,
    even NaN or a duplicated name, is ignored."""
    node, _, pub, col = start(executor, ros_context, spin_until)
    samples = [
        at(T0_NS, JOINTS, [1e6, -1e6, 1e6]),
        at(T0_NS + 10 * MS, JOINTS, [1e300, -1.7e308, 5e-324]),
        at(T0_NS + 300 * MS, ['elbow', 'elbow'] + JOINTS + ['wrist'], [NAN, INF, 0.1, 0.8, -0.2, -INF]),
        at(T0_NS + 310 * MS, ['elbow'] + JOINTS, [NAN, 0.1, 0.8, -0.2], [INF, 0.0, 0.0, 0.0]),
    ]
    for m in samples:
        pub.publish(m)
    assert spin_until(executor, lambda: col.all_have(len(samples)), 15.0), node.stream.stats
    assert node.stream.stats.rejected_total == 0
    for topic in PER_SAMPLE_TOPICS:
        assert all(finite_leaves(m) for m in col.msgs[topic]), topic
    est = col.msgs[outputs.STABILITY_TOPIC]
    np.testing.assert_allclose(est[3].humerothoracic_angles, [0.1, 0.8, -0.2])


def test_a_large_gap_restarts_the_rate_estimator_and_is_counted(executor, ros_context, spin_until):
    node, _, pub, col = start(executor, ros_context, spin_until)
    q = sweep(60, 20.0, 80.0)
    ks = list(range(30)) + list(range(130, 160))  # samples 30..129 (1 s) missing: over max_gap_s (0.25 s)
    samples = [(T0_NS + k * 10 * MS, q[j], None, None) for j, k in enumerate(ks)]
    for s, qq, _, _ in samples:
        pub.publish(joint_state(s, qq))
    assert spin_until(executor, lambda: col.all_have(len(samples)), 20.0)
    diag = col.fresh_diagnostics(executor, spin_until, FQN)
    assert diag['estimator_restarts'] == '1' and diag['lost_from_stamp_gaps'] == '100'
    assert diag['rejected'] == '0' and diag['processed'] == str(len(samples))
    est = col.msgs[outputs.STABILITY_TOPIC]
    _, ref = reference(samples)
    np.testing.assert_array_equal([m.muscle_forces for m in est], [o.result.muscle_forces for o in ref])
    assert ref[30].settling and not ref[29].settling  # the estimator started again after the gap


def test_a_corrupt_future_stamp_costs_a_few_samples_not_the_stream(executor, ros_context, spin_until):
    node, _, pub, col = start(executor, ros_context, spin_until)
    n = 40
    q = sweep(n)
    for k in range(n):
        stamp = T0_NS + k * 10 * MS
        pub.publish(joint_state(stamp + (10**17 if k == 10 else 0), q[k]))  # about 3 years ahead
    processed = n - (RESYNC_SAMPLES - 1)
    assert spin_until(executor, lambda: node.stream.stats.received == n and col.all_have(processed), 20.0)
    diag = col.fresh_diagnostics(executor, spin_until, FQN)
    assert diag['rejected_out_of_order'] == str(RESYNC_SAMPLES - 1) and diag['processed'] == str(processed)
    assert diag['estimator_restarts'] == '2'  # the jump ahead and the new timeline
    stamps = [stamp_of(m) for m in col.msgs[outputs.STABILITY_TOPIC]]
    assert stamps[-1] == T0_NS + (n - 1) * 10 * MS and stamps[10] == T0_NS + 10 * 10 * MS + 10**17
    assert stamps[11] == T0_NS + (10 + RESYNC_SAMPLES) * 10 * MS


def test_a_zero_stamp_inside_a_stamped_stream_is_counted_and_the_stream_recovers(executor, ros_context,
                                                                                 spin_until):
    """Stamps of another clock than the node's (here 2023, a replayed recording): one unstamped
    sample is stamped with the receive time, which puts it ahead of the stream; the stream
    resumes after RESYNC_SAMPLES samples on a new timeline."""
    node, _, pub, col = start(executor, ros_context, spin_until)
    n = 40
    q = sweep(n)
    for k in range(n):
        pub.publish(joint_state(0 if k == 10 else T0_NS + k * 10 * MS, q[k]))
    processed = n - (RESYNC_SAMPLES - 1)
    assert spin_until(executor, lambda: node.stream.stats.received == n and col.all_have(processed), 20.0)
    diag = col.fresh_diagnostics(executor, spin_until, FQN)
    assert diag['zero_stamp_receive_time'] == '1' and diag['rejected_out_of_order'] == str(RESYNC_SAMPLES - 1)
    assert stamp_of(col.msgs[outputs.STABILITY_TOPIC][10]) > T0_NS + n * 10 * MS  # the receive time: later
    for topic in PER_SAMPLE_TOPICS:
        assert all(finite_leaves(m) for m in col.msgs[topic]), topic


def test_a_hand_load_far_beyond_muscle_capacity_is_best_effort_finite_and_invalid(executor, ros_context,
                                                                                 spin_until):
    from std_msgs.msg import Float64

    # stale_timeout_s long: the diagnostics read below must not turn STALE on a slow machine
    # the paper preset (margin measure): an unbalanced estimate has no margin to judge
    node, feeder, pub, col = start(executor, ros_context, spin_until, {'load_timeout_s': 60.0,
                                                                        'stale_timeout_s': 60.0, 'preset': 'paper'})
    hand = feeder.create_publisher(Float64, 'hand_load', qos(10))
    assert spin_until(executor, lambda: hand.get_subscription_count() >= 1, 10.0)
    hand.publish(Float64(data=150.0))
    assert spin_until(executor, lambda: node._aux_received['hand_load'] == 1, 10.0)
    t1 = time.time_ns()
    n = 10
    for k in range(n):
        pub.publish(joint_state(t1 + k * 10 * MS, [0.0, math.radians(60.0), 0.0]))
    assert spin_until(executor, lambda: col.all_have(n), 10.0)
    for m in col.msgs[outputs.STABILITY_TOPIC]:
        assert m.hand_load == 150.0 and m.solver_status == m.SOLVE_BEST_EFFORT
        assert not m.valid and not m.anterior_instability and m.state == m.STATE_UNKNOWN
        assert m.moment_residual > 100.0 and max(m.muscle_forces) > 0.0
    assert [m.data for m in col.msgs[outputs.FLAG_TOPIC]] == [False] * n
    for topic in PER_SAMPLE_TOPICS:
        assert all(finite_leaves(m) for m in col.msgs[topic]), topic
    diag = col.fresh_diagnostics(executor, spin_until, FQN)
    assert diag['infeasible_solves'] == str(n) and diag['saturated_solves'] == str(n)
    assert diag['_level'] == 1 and diag['warning_state'] == 'unknown'


def test_non_finite_negative_and_huge_loads_and_wrenches_are_rejected_and_counted(executor, ros_context,
                                                                                   spin_until):
    from geometry_msgs.msg import WrenchStamped
    from std_msgs.msg import Float64

    node, feeder, pub, col = start(executor, ros_context, spin_until, {'load_timeout_s': 60.0})
    hand = feeder.create_publisher(Float64, 'hand_load', qos(100))
    wrench = feeder.create_publisher(WrenchStamped, 'interaction_wrench', qos(100))
    assert spin_until(executor, lambda: hand.get_subscription_count() and wrench.get_subscription_count(), 10.0)
    t_aux = time.time_ns()

    def w(force, torque, frame='humerus'):
        m = WrenchStamped()
        m.header.frame_id = frame
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(t_aux, 1_000_000_000)
        (m.wrench.force.x, m.wrench.force.y, m.wrench.force.z) = force
        (m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z) = torque
        return m

    good_kg, good_f, good_m = 2.0, (4.0, 10.0, -2.0), (0.0, 0.2, 0.0)
    hand.publish(Float64(data=good_kg))
    wrench.publish(w(good_f, good_m))
    assert spin_until(executor, lambda: node._aux_received['hand_load'] == 1
                      and node._aux_received['interaction_wrench'] == 1, 10.0)
    for kg in (NAN, INF, -INF, -3.0, 1e5, 1e300):
        hand.publish(Float64(data=kg))
    for f, m, frame in (((NAN, 0.0, 0.0), good_m, 'humerus'), (good_f, (0.0, INF, 0.0), 'humerus'),
                        ((2e7, 0.0, 0.0), good_m, 'humerus'), (good_f, (0.0, 0.0, -1e300), 'humerus'),
                        ((1.0, 1.0, 1.0), good_m, 'world'), ((1.0, 1.0, 1.0), good_m, '')):
        wrench.publish(w(f, m, frame))
    assert spin_until(executor, lambda: node._aux_received['hand_load'] == 7
                      and node._aux_received['interaction_wrench'] == 7, 10.0)
    t1 = time.time_ns() + 1
    q = sweep(10, 30.0, 50.0)
    samples = [(t1 + k * 10 * MS, q[k], None, None) for k in range(10)]
    for s, qq, _, _ in samples:
        pub.publish(joint_state(s, qq))
    assert spin_until(executor, lambda: col.all_have(10), 10.0)
    diag = col.fresh_diagnostics(executor, spin_until, FQN)
    expected = {'hand_load_non_finite': 3, 'hand_load_negative': 1, 'hand_load_out_of_range': 2,
                'wrench_non_finite': 2, 'wrench_out_of_range': 2, 'wrench_wrong_frame': 2}
    assert {k: int(diag[f'rejected_{k}']) for k in expected} == expected
    assert diag['rejected'] == '0'  # joint_states samples: none
    # the good load and wrench stayed in force: the outputs are the core's with them alone
    ref_stream, _ = reference([])
    ref_stream.add_hand_load(t_aux, good_kg)
    ref_stream.add_wrench(t_aux, 'humerus', good_f, good_m)
    ref = [ref_stream.process(s, JOINTS, list(qq)) for s, qq, _, _ in samples]
    est = col.msgs[outputs.STABILITY_TOPIC]
    assert [m.hand_load for m in est] == [good_kg] * 10
    np.testing.assert_array_equal([m.muscle_forces for m in est], [o.result.muscle_forces for o in ref])
    for topic in PER_SAMPLE_TOPICS:
        assert all(finite_leaves(m) for m in col.msgs[topic]), topic


def test_logging_under_a_flood_of_bad_input_stays_bounded(executor, ros_context, spin_until):
    from std_msgs.msg import Float64

    node, feeder, pub, col = start(executor, ros_context, spin_until, collector=False)
    lines = rosout_counter(feeder)
    hand = feeder.create_publisher(Float64, 'hand_load', qos(2000))
    assert spin_until(executor, lambda: hand.get_subscription_count() >= 1, 10.0)
    spin_until(executor, lambda: False, 0.3)
    lines.clear()  # the start-up lines
    started = time.monotonic()
    n_bad = 0
    q = [0.1, 0.7, -0.2]
    for burst in range(6):  # 6 bursts of 300 bad samples, alternating reasons, plus bad loads
        for k in range(300):
            stamp = T0_NS + (burst * 300 + k + 1) * MS
            pub.publish(at(stamp, JOINTS, [NAN, 0.0, 0.0]) if burst % 2 else at(stamp, JOINTS[:2], q[:2]))
            n_bad += 1
        for _ in range(50):  # within the hand_load queue (100)
            hand.publish(Float64(data=-1.0))
        assert spin_until(executor, lambda: node.stream.stats.received == n_bad
                          and node._aux_received['hand_load'] == 50 * (burst + 1), 10.0)
    elapsed = time.monotonic() - started
    pub.publish(at(T0_NS + 10_000 * MS, JOINTS, q))  # a good sample after the flood
    assert spin_until(executor, lambda: node.stream.stats.processed == 1, 10.0)
    spin_until(executor, lambda: False, 0.5)  # the last log messages arrive
    rejected = [t for _, t in lines if 'joint_states sample rejected' in t]
    hand_lines = [t for _, t in lines if 'hand_load rejected' in t]
    bound = math.ceil(elapsed / 1.0) + 1  # throttled to one line per second per call site
    assert 1 <= len(rejected) <= bound, (len(rejected), elapsed, rejected)
    assert 1 <= len(hand_lines) <= bound, (len(hand_lines), elapsed)
    assert len(lines) <= 2 * bound + 3, lines
    assert node.stream.stats.rejected_total == n_bad == 1800
    print(f'\nflood of {n_bad} bad samples and 300 bad hand loads in {elapsed:.2f} s: '
          f'{len(rejected)} + {len(hand_lines)} log lines')
    assert node.stream.stats.aux_rejected['hand_load_negative'] == 300


BURST_PUBLISHER = r'''
import json, sys, time
import rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
n, rate, t0 = int(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3])
rclpy.init()
node = rclpy.create_node('burst_publisher')
pub = node.create_publisher(JointState, 'joint_states', QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=n, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE))
deadline = time.monotonic() + 30.0
while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
    time.sleep(0.01)
time.sleep(0.5)
msg = JointState()
msg.name = ['humerothoracic_plane_of_elevation', 'humerothoracic_elevation', 'humerothoracic_axial_rotation']
period_ns = int(round(1e9 / rate))
start = time.perf_counter()
for k in range(n):
    due = start + k / rate
    while time.perf_counter() < due:
        pass
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t0 + k * period_ns, 1_000_000_000)
    msg.position = [0.1, 0.35 + 0.7 * k / n, -0.2]
    pub.publish(msg)
elapsed = time.perf_counter() - start
print(json.dumps({'published': n, 'elapsed_s': elapsed}), flush=True)
time.sleep(1.0)
node.destroy_node()
rclpy.try_shutdown()
'''


def test_a_burst_at_5_khz_is_processed_or_counted_lost_never_silently(executor, ros_context, spin_until):
    """5000 samples at 5 kHz from another process, more than the node computes per second and
    more than its queue holds: every sample is processed, or counted lost from the stamp gap."""
    n, rate = 5000, 5000.0
    # the default preset (about 2-3 kHz here). Steady every-second losses behind the full queue
    # once passed for a change of source rate and went uncounted (3026 received, 143 counted of
    # 5000); the wait in the queue, from the message info, now tells a backlog from a new rate
    node, _, _, _ = start(executor, ros_context, spin_until, {}, collector=False)
    child = subprocess.Popen([sys.executable, '-c', BURST_PUBLISHER, str(n), str(rate), str(T0_NS)],
                             env=child_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        st = node.stream.stats
        assert spin_until(executor, lambda: child.poll() is not None and st.received + st.lost >= n, 90.0), \
            (st.received, st.lost, child.poll())
        spin_until(executor, lambda: False, 0.5)  # nothing else arrives
        out, err = child.communicate(timeout=10)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    assert child.returncode == 0, err
    report = json.loads(out.strip().splitlines()[-1])
    assert report['published'] == n and report['elapsed_s'] < 10.0
    assert st.processed == st.received and st.rejected_total == 0
    assert st.received + st.lost == n, (st.received, st.lost)
    assert node._published == st.processed and node._output_errors == 0
    print(f'\n5 kHz burst: {n} sent in {report["elapsed_s"]:.2f} s, processed {st.processed}, '
          f'lost (counted from stamp gaps) {st.lost}')


def test_rejected_samples_are_not_lost_and_a_pause_is_not_loss_in_the_diagnostics(executor, ros_context, spin_until):
    """The node counted rejected samples again as lost (15 001 sent, 900 rejected, lost 900), and a
    pause between two sessions as loss (14 273 for 14 s at 1 kHz)."""
    node, _, pub, col = start(executor, ros_context, spin_until)
    q = sweep(120, 20.0, 60.0)
    bad = {30, 31, 60, 90}
    sent = []
    for k in range(120):
        stamp = T0_NS + k * 10 * MS + (5000 * MS if k >= 80 else 0)  # a 5 s pause before sample 80
        sent.append(at(stamp, JOINTS, [q[k][0], NAN, q[k][2]]) if k in bad else joint_state(stamp, q[k]))
    for m in sent:
        pub.publish(m)
    assert spin_until(executor, lambda: col.all_have(120 - len(bad)), 20.0), node.stream.stats
    diag = col.fresh_diagnostics(executor, spin_until, FQN)
    assert diag['received'] == '120' and diag['processed'] == '116' and diag['rejected'] == '4'
    assert diag['lost_from_stamp_gaps'] == '0' and diag['pauses'] == '1' and diag['expected_samples'] == '120'
    assert node.get_parameter('session_gap_s').value == 2.0
