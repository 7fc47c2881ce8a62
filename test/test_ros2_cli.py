"""The package as a ROS user runs it: ``ros2 pkg``, ``ros2 run``, ``ros2 param``, ``ros2 service``,
``ros2 interface`` and ``ros2 launch``, the real upstream tools, over real DDS.

The package is built with colcon into a workspace of its own (the venv as the underlay) and
every command runs in a shell that sourced ``install/setup.bash``. Each long-running command is
started in a session of its own and stopped as a terminal stops it: SIGINT to its whole process
group. It must then exit 0 with no traceback, having delivered its outputs.

The tools have no wheels on PyPI: ``make ros2cli`` installs them from ``../shared/ros2-sources``
(``make test`` does it when that folder exists). Without them these tests skip, saying so;
with ``SHOULDER_ROS_REQUIRE_ROS2_CLI=1`` (set by .ci/run) they fail instead.
"""

from __future__ import annotations

import importlib.util
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from node_harness import T0_NS, Collector, joint_state, qos, stamp_of, sweep
from ros_support import child_env
from shoulder_ros import outputs

REPO = Path(__file__).resolve().parent.parent
VENV = Path(sys.prefix)
#: the ros2 command (SHOULDER_ROS_ROS2: another one, e.g. to check the skip)
ROS2 = Path(os.environ.get('SHOULDER_ROS_ROS2', VENV / 'bin' / 'ros2'))
REQUIRED = os.environ.get('SHOULDER_ROS_REQUIRE_ROS2_CLI', '') not in ('', '0')
HOW_TO_GET_THEM = ('`make ros2cli` installs them into .venv from ../shared/ros2-sources (the upstream '
                   'sources; see its README.md), or run on a full ROS 2 Jazzy install')
MODULES = ('ros2cli', 'ros2run', 'ros2pkg', 'ros2param', 'ros2service', 'ros2interface', 'ros2launch', 'launch',
           'launch_ros', 'composition_interfaces')
MS = 1_000_000


def _missing_tools() -> list[str]:
    missing = [] if ROS2.is_file() else [str(ROS2)]
    return missing + [m for m in MODULES if importlib.util.find_spec(m) is None]


@pytest.fixture(scope='module')
def workspace(tmp_path_factory):
    """(environment of a shell that sourced the workspace, install prefix of shoulder_ros)."""
    missing = _missing_tools()
    if missing:
        message = f'the ROS 2 command-line and launch tools are missing ({", ".join(missing)}): {HOW_TO_GET_THEM}'
        if REQUIRED:
            pytest.fail(message + ' [SHOULDER_ROS_REQUIRE_ROS2_CLI is set]')
        pytest.skip(message)
    ws = tmp_path_factory.mktemp('ws')
    env = child_env(AMENT_PREFIX_PATH=str(VENV), CMAKE_PREFIX_PATH=str(VENV))
    env.pop('PYTHONPATH', None)
    build = subprocess.run(
        [str(VENV / 'bin' / 'colcon'), '--log-base', str(ws / 'log'), 'build', '--base-paths', str(REPO),
         '--packages-select', 'shoulder_ros', '--build-base', str(ws / 'build'), '--install-base', str(ws / 'install')],
        cwd=ws, env=env, capture_output=True, text=True, timeout=300, check=False)
    assert build.returncode == 0, build.stdout + build.stderr
    # the underlay first, then the workspace (README: AMENT_PREFIX_PATH before sourcing)
    dump = subprocess.run(
        ['bash', '-c', f'export AMENT_PREFIX_PATH={VENV} && source {ws}/install/setup.bash && env -0'],
        env=env, capture_output=True, timeout=60, check=True).stdout.decode()
    shell = dict(item.split('=', 1) for item in dump.split('\0') if '=' in item)
    shell['PATH'] = os.pathsep.join([str(VENV / 'bin'), shell.get('PATH', '')])
    shell.pop('_ROS_WHEELS_BOOTSTRAP_COMPLETE', None)
    # the installed copy's compiled stages are cached beside it: compiled here, once (20-60 s on
    # a loaded machine), as a first run after a build compiles them, so that the tests' start-up
    # limits measure starting, not compiling
    warm = subprocess.run([str(VENV / 'bin' / 'python3'), '-c',
                           'from shoulder_ros.model import warm_up_presets; warm_up_presets()'],
                          env=shell, capture_output=True, text=True, timeout=600, check=False, cwd=ws)
    assert warm.returncode == 0, warm.stdout + warm.stderr
    yield shell, ws / 'install' / 'shoulder_ros'
    # a command may have started the ros2 daemon of this domain: stop it
    subprocess.run([str(ROS2), 'daemon', 'stop'], env=shell, capture_output=True, timeout=60, check=False)


def ros2(env, *args, timeout=60.0) -> subprocess.CompletedProcess:
    """One short ros2 command; its output as text."""
    return subprocess.run([str(ROS2), *args], env=env, capture_output=True, text=True, timeout=timeout, check=False,
                          stdin=subprocess.DEVNULL)


class Session:
    """A long-running command in a session of its own, stopped like a terminal stops it."""

    def __init__(self, args, env, log: Path):
        self.log_path = log
        self._f = open(log, 'w')  # noqa: SIM115
        self.proc = subprocess.Popen([str(a) for a in args], env=env, stdout=self._f, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, start_new_session=True)

    def log(self) -> str:
        if not self._f.closed:
            self._f.flush()
        return self.log_path.read_text()

    def ctrl_c(self, timeout=30.0) -> int:
        """SIGINT to the whole process group (a terminal's Ctrl-C); the exit code."""
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGINT)
        try:
            return self.proc.wait(timeout)
        finally:
            self.close()

    def close(self):
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            self.proc.wait()
        else:  # children that outlived the leader
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
        self._f.close()


def _namespace(tag):
    return f'/cli{os.getpid()}_{tag}'


def assert_clean(log: str):
    assert 'Traceback' not in log, log
    assert 'KeyboardInterrupt' not in log, log
    assert 'process has died' not in log, log


def test_without_the_tools_the_tests_skip_with_a_message_or_fail_when_required(tmp_path):
    env = child_env(SHOULDER_ROS_ROS2=str(tmp_path / 'no' / 'ros2'))
    env.pop('SHOULDER_ROS_REQUIRE_ROS2_CLI', None)
    cmd = [sys.executable, '-m', 'pytest', '-q', '-rs', '-p', 'no:cacheprovider', str(Path(__file__)),
           '-k', 'test_pkg_executables_and_prefix']
    out = subprocess.run(cmd, env=env, cwd=REPO, capture_output=True, text=True, timeout=120, check=False)
    assert out.returncode == 0 and '1 skipped' in out.stdout, out.stdout + out.stderr
    assert 'make ros2cli' in out.stdout and 'ros2-sources' in out.stdout, out.stdout
    out = subprocess.run(cmd, env=dict(env, SHOULDER_ROS_REQUIRE_ROS2_CLI='1'), cwd=REPO, capture_output=True,
                         text=True, timeout=120, check=False)
    assert out.returncode != 0 and '1 error' in out.stdout, out.stdout + out.stderr
    assert 'SHOULDER_ROS_REQUIRE_ROS2_CLI is set' in out.stdout


@pytest.mark.ros
def test_pkg_executables_and_prefix(workspace):
    env, prefix = workspace
    out = ros2(env, 'pkg', 'executables', 'shoulder_ros')
    assert out.returncode == 0, out.stderr
    assert {'shoulder_ros stability_node', 'shoulder_ros motion_source'} <= set(out.stdout.split('\n'))
    out = ros2(env, 'pkg', 'prefix', 'shoulder_ros')
    assert out.stdout.strip() == str(prefix)
    assert (prefix / 'share' / 'shoulder_ros' / 'config' / 'stability_node.yaml').is_file()


@pytest.mark.ros
def test_interface_show_lists_the_package_messages(workspace):
    env, _ = workspace
    out = ros2(env, 'interface', 'package', 'shoulder_msgs')
    assert out.returncode == 0, out.stderr
    assert set(out.stdout.split()) == {'shoulder_msgs/msg/Locus', 'shoulder_msgs/msg/MuscleForce',
                                       'shoulder_msgs/msg/MuscleForces', 'shoulder_msgs/msg/StabilityEstimate'}
    out = ros2(env, 'interface', 'show', 'shoulder_msgs/msg/MuscleForces')
    assert out.returncode == 0, out.stderr
    assert 'MuscleForce[] muscles' in out.stdout
    for field in ('string name', 'float64 force', 'float64 activation', 'float64 stress'):
        assert field in out.stdout, field  # nested definitions are expanded
    out = ros2(env, 'interface', 'show', 'shoulder_msgs/msg/StabilityEstimate')
    assert out.returncode == 0, out.stderr
    for field in ('geometry_msgs/Wrench[] group_wrenches', 'Locus[] group_loci', 'float64 anterior_capacity_used',
                  'string stability_measure', 'uint8 STATE_UNSTABLE=2'):
        assert field in out.stdout, field


def _feed_and_collect(executor, ros_context, spin_until, ns, n, log):
    """Feed n samples into ns/joint_states; the collector once every per-sample topic has them."""
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    col = Collector(ros_context, namespace=ns)
    executor.add_node(col.node)
    feeder = Node('cli_feeder', namespace=ns, context=ros_context)
    executor.add_node(feeder)
    pub = feeder.create_publisher(JointState, 'joint_states', qos(100))
    assert spin_until(executor, lambda: pub.get_subscription_count() >= 1 and all(
        feeder.count_publishers(f'{ns}/{t}') >= 1 for t in outputs.TOPICS), 60.0), log()
    spin_until(executor, lambda: False, 0.5)  # let the reliable output connections complete
    q = sweep(n, 15.0, 45.0)
    stamps = [T0_NS + k * 10 * MS for k in range(n)]
    for k in range(n):
        pub.publish(joint_state(stamps[k], q[k]))
    assert spin_until(executor, lambda: col.all_have(n), 30.0), log()
    return col, stamps


@pytest.mark.ros
@pytest.mark.slow
def test_ros2_run_with_the_installed_params_file_then_param_service_and_ctrl_c(workspace, executor, ros_context,
                                                                              spin_until, tmp_path):
    env, prefix = workspace
    ns = _namespace('run')
    fqn = f'{ns}/stability_node'
    params = prefix / 'share' / 'shoulder_ros' / 'config' / 'stability_node.yaml'
    run = Session([ROS2, 'run', 'shoulder_ros', 'stability_node', '--ros-args', '-r', f'__ns:={ns}',
                   '--params-file', params], env, tmp_path / 'run.log')
    try:
        col, stamps = _feed_and_collect(executor, ros_context, spin_until, ns, 20, run.log)
        named = col.msgs[outputs.NAMED_MUSCLE_TOPIC]
        assert [stamp_of(m) for m in named] == stamps
        est = col.msgs[outputs.STABILITY_TOPIC]
        assert [m.name for m in named[-1].muscles] == list(est[-1].muscle_names)
        np.testing.assert_array_equal([m.force for m in named[-1].muscles], est[-1].muscle_forces)

        # a run-time parameter: set, then read back
        out = ros2(env, 'param', 'set', '--no-daemon', '--spin-time', '5', fqn, 'threshold_deg', '5.0')
        assert out.returncode == 0 and 'Set parameter successful' in out.stdout, out.stdout + out.stderr
        out = ros2(env, 'param', 'get', '--no-daemon', '--spin-time', '5', fqn, 'threshold_deg')
        assert out.returncode == 0 and '5.0' in out.stdout, out.stdout + out.stderr
        # a read-only one is refused, with the reason
        out = ros2(env, 'param', 'set', '--no-daemon', '--spin-time', '5', fqn, 'queue_depth', '10')
        assert 'Set parameter successful' not in out.stdout, out.stdout
        assert re.search(r'read.only', out.stdout + out.stderr, re.IGNORECASE), out.stdout + out.stderr
        out = ros2(env, 'param', 'get', '--no-daemon', '--spin-time', '5', fqn, 'queue_depth')
        assert out.returncode == 0 and '10' not in out.stdout.split(), out.stdout

        # ~/reset clears the counters
        out = ros2(env, 'service', 'call', f'{fqn}/reset', 'std_srvs/srv/Trigger', timeout=60.0)
        assert out.returncode == 0 and 'success=True' in out.stdout, out.stdout + out.stderr
        # diagnostics queued while the service call ran may predate the reset: wait for a later one
        assert spin_until(executor, lambda: (col.diagnostics_of(fqn) or {}).get('processed') == '0', 10.0), \
            col.diagnostics_of(fqn)
        assert col.diagnostics_of(fqn)['published_samples'] == '0'
    finally:
        t = time.monotonic()
        code = run.ctrl_c()
    log = run.log()
    assert code == 0, log
    assert time.monotonic() - t < 20.0
    assert_clean(log)
    assert 'parameters changed: threshold_deg=5.0' in log, log


@pytest.mark.ros
@pytest.mark.slow
def test_sigterm_to_the_node_under_ros2_run_ends_both_cleanly(workspace, tmp_path):
    """ros2 run does not forward SIGTERM (upstream); SIGTERM to the node itself ends it with 0."""
    import psutil

    env, _ = workspace
    ns = _namespace('term')
    run = Session([ROS2, 'run', 'shoulder_ros', 'stability_node', '--ros-args', '-r', f'__ns:={ns}'], env,
                  tmp_path / 'run.log')
    try:
        deadline = time.monotonic() + 60.0
        while 'ready:' not in run.log():
            assert time.monotonic() < deadline and run.proc.poll() is None, run.log()
            time.sleep(0.1)
        (node,) = [p for p in psutil.Process(run.proc.pid).children(recursive=True)
                   if 'stability_node' in ' '.join(p.cmdline())]
        node.send_signal(signal.SIGTERM)
        code = run.proc.wait(30.0)
    finally:
        run.close()
    assert code == 0, run.log()
    assert_clean(run.log())


@pytest.mark.ros
@pytest.mark.slow
def test_ros2_launch_with_its_arguments_and_ctrl_c(workspace, executor, ros_context, spin_until, tmp_path):
    """namespace, params_file, joint_states (remap), log_level and demo_motion; Ctrl-C ends every
    process cleanly (launch sends each node a second SIGINT after the terminal's)."""
    from rclpy.node import Node
    from rclpy.parameter_client import AsyncParameterClient
    from sensor_msgs.msg import JointState

    env, prefix = workspace
    ns = _namespace('launch')
    text = (prefix / 'share' / 'shoulder_ros' / 'config' / 'stability_node.yaml').read_text()
    params = tmp_path / 'params.yaml'
    params.write_text(text.replace('marker_rate_hz: 30.0', 'marker_rate_hz: 0.0')
                      .replace('queue_depth: 2000', 'queue_depth: 1234'))
    remapped = f'{ns}/mocap/joint_states'
    launch = Session([ROS2, 'launch', 'shoulder_ros', 'stability.launch.py', f'namespace:={ns}',
                      f'params_file:={params}', f'joint_states:={remapped}', 'log_level:=info',
                      'demo_motion:=true', 'use_sim_time:=false'], env, tmp_path / 'launch.log')
    try:
        col = Collector(ros_context, namespace=ns)
        executor.add_node(col.node)
        probe = Node('cli_probe', namespace=ns, context=ros_context)
        executor.add_node(probe)
        inputs = []
        probe.create_subscription(JointState, remapped, inputs.append, qos(1000))

        def processed_inputs():  # estimates of samples this probe saw too (it may subscribe after the node starts)
            seen = {stamp_of(m) for m in inputs}
            return sum(stamp_of(m) in seen for m in col.msgs[outputs.STABILITY_TOPIC])

        assert spin_until(executor, lambda: col.all_have(20) and len(inputs) > 20 and processed_inputs() >= 10,
                          90.0), launch.log()
        # the motion source's samples on the remapped topic are what the node processed
        by_stamp = {stamp_of(m): m for m in inputs}
        est = col.msgs[outputs.STABILITY_TOPIC]
        matched = [m for m in est if stamp_of(m) in by_stamp]
        assert len(matched) >= 10
        m = matched[-1]
        np.testing.assert_allclose(m.humerothoracic_angles, by_stamp[stamp_of(m)].position, atol=1e-12)
        assert col.count(outputs.MARKERS_TOPIC) == 0  # marker_rate_hz 0.0 from the params file
        client = AsyncParameterClient(probe, f'{ns}/stability_node')
        assert client.wait_for_services(timeout_sec=20.0)
        future = client.get_parameters(['queue_depth', 'use_sim_time'])
        assert spin_until(executor, future.done, 10.0)
        values = future.result().values
        assert (values[0].integer_value, values[1].bool_value) == (1234, False)
    finally:
        t = time.monotonic()
        code = launch.ctrl_c(timeout=40.0)
    log = launch.log()
    assert code == 0, log
    assert time.monotonic() - t < 30.0
    assert_clean(log)
    assert re.search(r'\[stability_node-\d+\]: process has finished cleanly', log), log
    assert re.search(r'\[motion_source-\d+\]: process has finished cleanly', log), log
