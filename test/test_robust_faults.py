"""Faults with real processes: the input publisher killed and restarted, the node killed and
restarted mid-stream, ``bag process`` killed, out of file space, or denied its output folder.

(test_bag_process.py covers SIGINT/SIGTERM, a full disk simulated in the writer, existing
outputs and read-only system folders; this adds the faults only real processes show.)
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from ros_support import child_env
from shoulder_ros import outputs
from shoulder_ros.bag.writer import TEMP_PREFIX
from node_harness import JOINTS, Collector, qos, reference, stamp_of, start
from test_bag_process import session, table_rows, temp_leftovers, write_bag

BIN = Path(sys.executable).parent
MS = 1_000_000
FQN = '/stability_node'
PERIOD_NS = 5 * MS  # 200 Hz


def pose_at(stamp_ns):
    """A slow motion as a function of time, so a restarted publisher continues it smoothly."""
    t = (stamp_ns % (20 * 1_000_000_000)) * 1e-9
    return [0.1, math.radians(40.0 + 20.0 * math.sin(2 * math.pi * t / 20.0)), -0.2]


STREAM_PUBLISHER = r'''
import sys, time, math
import rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
period_ns = int(sys.argv[1])
rclpy.init()
node = rclpy.create_node('robot_driver')
pub = node.create_publisher(JointState, 'joint_states', QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE))
msg = JointState()
msg.name = ['humerothoracic_plane_of_elevation', 'humerothoracic_elevation', 'humerothoracic_axial_rotation']
# a hardware-timed stream: stamps on a fixed grid of the system clock, published when due
k = time.time_ns() // period_ns + 1
while True:
    stamp = k * period_ns
    delay = (stamp - time.time_ns()) * 1e-9
    if delay > 0:
        time.sleep(delay)
    t = (stamp % (20 * 1_000_000_000)) * 1e-9
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
    msg.position = [0.1, math.radians(40.0 + 20.0 * math.sin(2 * math.pi * t / 20.0)), -0.2]
    pub.publish(msg)
    k += 1
'''


def _publisher(env=None):
    return subprocess.Popen([sys.executable, '-c', STREAM_PUBLISHER, str(PERIOD_NS)], env=env or child_env(),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL)


def _kill(proc):
    if proc.poll() is None:
        proc.kill()
    proc.wait(30)


def test_input_publisher_killed_and_restarted(executor, ros_context, spin_until):
    """SIGKILL of the driver: the node keeps running, reports STALE, and when a new driver comes
    up it goes on, with the outage counted (lost samples from the stamp gap, a restart of the
    rate estimator) and every sample after it processed as by a clean stream."""
    # session_gap_s well above the outage (the new driver takes 1-3 s to start on a loaded machine):
    # the outage is then lost samples, not a pause between two sessions
    node, _, _, col = start(executor, ros_context, spin_until, {'stale_timeout_s': 0.3,
                                                                 'diagnostics_period_s': 0.1,
                                                                 'session_gap_s': 60.0})
    st = node.stream.stats
    first = _publisher()
    second = None
    try:
        assert spin_until(executor, lambda: st.processed >= 60, 60.0), first.stderr
        first.kill()
        first.wait(30)
        killed_at = st.processed
        assert spin_until(executor, lambda: (col.diagnostics_of(FQN) or {}).get('_level') == 3, 10.0)
        assert 'no joint_states' in col.diagnostics_of(FQN)['_message']
        stale_at = st.processed
        second = _publisher()
        assert spin_until(executor, lambda: st.processed >= stale_at + 60, 60.0)
        # back from STALE to WARN (samples were lost), read while the new driver still publishes:
        # once it is stopped too the node goes STALE again after stale_timeout_s
        assert spin_until(executor, lambda: (col.diagnostics_of(FQN) or {}).get('_level') != 3, 10.0)
        recovered = col.diagnostics_of(FQN)
    finally:
        _kill(first)
        if second is not None:
            _kill(second)
    spin_until(executor, lambda: col.all_have(st.processed), 10.0)
    assert stale_at <= killed_at + 5  # a sample or two in flight at most
    est = col.msgs[outputs.STABILITY_TOPIC]
    stamps = np.array([stamp_of(m) for m in est])
    steps = np.diff(stamps)
    (gap,) = np.nonzero(steps > PERIOD_NS)[0]  # one outage, else a regular stream
    outage_samples = int(round(steps[gap] / PERIOD_NS)) - 1
    assert steps[gap] > 0.3e9  # at least the STALE timeout
    assert st.lost == outage_samples and st.restarts == 1 and st.rejected_total == 0
    assert recovered['_level'] == 1, recovered  # WARN: samples were lost
    diag = col.fresh_diagnostics(executor, spin_until, FQN)
    assert int(diag['lost_from_stamp_gaps']) == outage_samples and diag['estimator_restarts'] == '1'
    print(f'\npublisher outage: {steps[gap] * 1e-9:.2f} s, {outage_samples} samples counted lost, '
          f'{len(est)} processed')
    # the samples after the outage equal a stream that starts there
    after = [(int(s), pose_at(int(s)), None, None) for s in stamps[gap + 1:]]
    _, ref = reference(after)
    np.testing.assert_allclose([m.muscle_forces for m in est[gap + 1:]], [o.result.muscle_forces for o in ref],
                               atol=1e-6, rtol=0)


def test_node_killed_and_restarted_mid_stream(executor, ros_context, spin_until, tmp_path):
    """SIGKILL of the node while a driver streams at 200 Hz: a new node takes the stream up from
    the first sample it receives, exactly as a fresh stream (rate estimator started afresh)."""
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    ns = f'/restart{os.getpid()}'
    col = Collector(ros_context, namespace=ns)
    executor.add_node(col.node)
    driver = Node('driver', namespace=ns, context=ros_context)
    executor.add_node(driver)
    pub = driver.create_publisher(JointState, 'joint_states', qos(100))
    sent = []

    def tick():
        stamp = (time.time_ns() // PERIOD_NS + 1) * PERIOD_NS
        if sent and stamp <= sent[-1]:
            stamp = sent[-1] + PERIOD_NS
        msg = JointState()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
        msg.name = list(JOINTS)
        msg.position = pose_at(stamp)
        pub.publish(msg)
        sent.append(stamp)

    driver.create_timer(PERIOD_NS * 1e-9, tick)
    cmd = [str(BIN / 'stability_node'), '--ros-args', '-r', f'__ns:={ns}', '-p', 'marker_rate_hz:=0.0']
    logs = [open(tmp_path / f'node{k}.log', 'w') for k in range(2)]  # noqa: SIM115
    nodes = []
    est = col.msgs[outputs.STABILITY_TOPIC]
    try:
        nodes.append(subprocess.Popen(cmd, env=child_env(), stdout=logs[0], stderr=subprocess.STDOUT))
        assert spin_until(executor, lambda: len(est) >= 40, 60.0), (tmp_path / 'node0.log').read_text()
        nodes[0].send_signal(signal.SIGKILL)
        assert nodes[0].wait(30) == -signal.SIGKILL
        spin_until(executor, lambda: False, 0.3)  # the stream goes on with nobody listening
        n_first = len(est)
        nodes.append(subprocess.Popen(cmd, env=child_env(), stdout=logs[1], stderr=subprocess.STDOUT))
        assert spin_until(executor, lambda: len(est) >= n_first + 60, 60.0), (tmp_path / 'node1.log').read_text()
    finally:
        for p in nodes:
            _kill(p)
        for f in logs:
            f.close()
    first_new = stamp_of(est[n_first])
    assert first_new - stamp_of(est[n_first - 1]) > 0.3e9  # the outage, visible in the output stamps
    # the new node's stream began at one of the samples sent after the kill: find it, then every
    # output of the new node equals a fresh stream begun there, field for field
    new = est[n_first:]
    j_out, j_end = sent.index(first_new), sent.index(stamp_of(new[-1]))
    last_old = stamp_of(est[n_first - 1])
    matched = None
    for j in range(j_out, max(j_out - 1000, 0), -1):  # most likely at once, or a few before
        if sent[j] <= last_old:
            break
        _, ref = reference([(s, pose_at(s), None, None) for s in sent[j:j_end + 1]])
        by_stamp = {o.stamp_ns: o for o in ref}
        if all(stamp_of(m) in by_stamp and np.array_equal(m.muscle_forces, by_stamp[stamp_of(m)].result.muscle_forces)
               for m in new):
            matched = j
            break
    assert matched is not None, 'the new node did not start like a fresh stream'
    print(f'\nnode outage: {(first_new - stamp_of(est[n_first - 1])) * 1e-9:.2f} s; the new node began '
          f'{j_out - matched} samples before its first collected output')
    stamps = [stamp_of(m) for m in new]
    assert np.all(np.diff(stamps) > 0) and all(s in set(sent) for s in stamps)
    assert 'Traceback' not in (tmp_path / 'node1.log').read_text()


# -- bag process ----------------------------------------------------------------------------------
def _bag_cmd(bag, out, *extra):
    return [sys.executable, '-m', 'shoulder_ros.cli', 'bag', 'process', str(bag), '-o', str(out), *extra]


def test_bag_process_killed_leaves_no_output_and_a_rerun_completes(tmp_path):
    """SIGKILL cannot be caught: the output path stays absent (only a hidden temporary folder is
    left), and running the same command again writes the complete output."""
    bag = write_bag(tmp_path / 'long', session(duration=30.0, extras=False))
    out, csv = tmp_path / 'out', tmp_path / 't.csv'
    proc = subprocess.Popen(_bag_cmd(bag, out, '--csv', csv), env=child_env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while not any(tmp_path.glob(TEMP_PREFIX + '*/out/out.mcap')):
            assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
            time.sleep(0.05)
        time.sleep(0.3)
        assert proc.poll() is None, 'finished before the kill: make the bag longer'
        proc.kill()
        proc.wait(30)
    finally:
        _kill(proc)
    assert proc.returncode == -signal.SIGKILL
    assert not out.exists() and not csv.exists()
    left = temp_leftovers(tmp_path)
    assert left and all(name.startswith(TEMP_PREFIX) for name in left)  # hidden, never the output name
    done = subprocess.run(_bag_cmd(bag, out, '--csv', csv), env=child_env(), capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    assert '/joint_states: 3001 read = 3001 processed + 0 rejected' in done.stdout, done.stdout
    assert out.is_dir() and csv.is_file() and len(csv.read_text().splitlines()) == 3002


def _limit_file_size(limit):
    def apply():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return apply


def test_bag_process_out_of_file_space_fails_cleanly(tmp_path):
    """A real write failure in the middle of the output (the file-size limit of the process:
    EFBIG, as ENOSPC on a full disk): a clear error, exit code 1, nothing left behind."""
    bag = write_bag(tmp_path / 'in', session(duration=5.0, extras=False))
    out, csv = tmp_path / 'out', tmp_path / 't.csv'
    done = subprocess.run(_bag_cmd(bag, out, '--csv', csv), env=child_env(), capture_output=True, text=True,
                          timeout=300, preexec_fn=_limit_file_size(256 * 1024))
    assert done.returncode == 1, (done.returncode, done.stdout, done.stderr)
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('shoulder-stability bag process: error: '), done.stderr
    # the message names the file being written (today the temporary one next to the output)
    assert 'File too large' in lines[0] and str(tmp_path) in lines[0]
    assert not out.exists() and not csv.exists() and temp_leftovers(tmp_path) == []


def _without_dac_override():
    """As root, drop the capabilities that bypass file permissions (for the exec'd child)."""
    import ctypes

    libc = ctypes.CDLL(None, use_errno=True)
    PR_CAPBSET_DROP, CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH = 24, 1, 2
    for cap in (CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH):
        if libc.prctl(PR_CAPBSET_DROP, cap, 0, 0, 0) != 0:
            raise OSError(ctypes.get_errno(), 'prctl(PR_CAPBSET_DROP) failed')


def test_bag_process_denied_its_output_folder_fails_cleanly(tmp_path):
    """A folder without write permission, for real (as root, the child runs without the
    capability that lets root write anywhere)."""
    bag = write_bag(tmp_path / 'in', session(duration=0.3, extras=False))
    locked = tmp_path / 'locked'
    locked.mkdir()
    locked.chmod(0o555)
    try:
        done = subprocess.run(_bag_cmd(bag, locked / 'out', '--csv', locked / 't.csv'), env=child_env(),
                              capture_output=True, text=True, timeout=300,
                              preexec_fn=_without_dac_override if os.geteuid() == 0 else None)
        assert done.returncode == 1, (done.stdout, done.stderr)
        lines = done.stderr.strip().splitlines()
        assert len(lines) == 1 and re.search(r'permission denied writing .*locked/out', lines[0]), done.stderr
        assert list(locked.iterdir()) == []
    finally:
        locked.chmod(0o755)


# -- a worker process of the local engine killed ------------------------------------------------
def _run_local_archive_killing(tmp_path, names, doomed, every=False):
    """``bag process`` of bags ``names`` on the local engine (2 workers), SIGKILLing the first
    worker seen writing the bag ``doomed`` (``every``: each one). Returns (results, killed pids, jobs)."""
    import threading

    from shoulder_ros.bag.archive import run_archive
    from shoulder_ros.bag.motion import write_motion_bag
    from shoulder_ros.bag.process import ProcessOptions, plan_jobs
    from shoulder_ros.motions import builtin_motion

    bags = tmp_path / "sessions"
    bags.mkdir()
    for name in names:
        t, q = builtin_motion("abduction_external_rotation", duration=25.0, rate_hz=100.0)
        write_motion_bag(bags / name, t, q)
    out = tmp_path / "out"
    jobs, _ = plan_jobs([bags], out, tmp_path / "tables")
    results, errors, killed = [], [], []

    def run():
        try:
            results.extend(run_archive(jobs, ProcessOptions(), engine="local", workers=2, summary=out / "summary.csv"))
        except BaseException as err:  # noqa: BLE001 - shown by the assertion below
            errors.append(err)

    th = threading.Thread(target=run)
    th.start()
    deadline = time.monotonic() + 240
    while th.is_alive() and time.monotonic() < deadline and (every or not killed):
        for tmp in out.glob(TEMP_PREFIX + "*") if out.exists() else ():
            pid = int(tmp.name[len(TEMP_PREFIX):].split("-", 1)[0])
            if pid not in killed and pid != os.getpid() and any(tmp.glob(f"{doomed}/*.mcap")):
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGKILL)
                killed.append(pid)
        time.sleep(0.005)
    th.join(timeout=240)
    assert not th.is_alive() and not errors, errors
    return results, killed, jobs


def _assert_equal_to_serial_and_nothing_partial(tmp_path, results, names_ok):
    from shoulder_ros.bag.process import process_bag

    out, tables = tmp_path / "out", tmp_path / "tables"
    by_name = {Path(r.input).name: r for r in results}
    for name in names_ok:
        assert by_name[name].status == "ok", by_name[name].error
        process_bag(tmp_path / "sessions" / name, tmp_path / f"serial_{name}", csv=tmp_path / f"serial_{name}.csv")
        assert table_rows(tables / f"{name}.csv") == table_rows(tmp_path / f"serial_{name}.csv")
    # the dead workers' temporary folders were removed; only finished outputs and the summary
    assert sorted(p.name for p in out.iterdir()) == sorted(list(names_ok) + ["summary.csv"])
    assert [p.name for p in tables.iterdir() if p.name.startswith(TEMP_PREFIX) or p.name.endswith(".part")] == []


def test_a_killed_local_worker_has_its_bag_rerun_and_the_other_bags_complete(tmp_path):
    """SIGKILL of a worker of the local pool (``--jobs``) while it writes a bag: the pool breaks,
    the bags it had not finished run again in a new one, and every bag completes."""
    names = ("long_a", "long_b")
    results, killed, _ = _run_local_archive_killing(tmp_path, names, "long_a")
    assert len(killed) == 1, "no worker was seen writing: make the bags longer"
    assert all(r.worker.rsplit(":", 1)[1] != str(killed[0]) for r in results)
    _assert_equal_to_serial_and_nothing_partial(tmp_path, results, names)


def test_a_bag_whose_worker_dies_every_time_is_reported_failed_and_the_others_complete(tmp_path):
    """A bag that kills its worker whenever it runs (killed, say, for memory): run again alone
    after the first death, reported failed after the second; the other bags complete."""
    names = ("doomed", "long_a")
    results, killed, _ = _run_local_archive_killing(tmp_path, names, "doomed", every=True)
    by_name = {Path(r.input).name: r for r in results}
    assert by_name["doomed"].status == "failed"
    assert "its worker process died while processing it, twice (the second time alone)" in by_name["doomed"].error
    assert len(killed) == 2, killed  # once among the others, once alone
    _assert_equal_to_serial_and_nothing_partial(tmp_path, results, ("long_a",))
