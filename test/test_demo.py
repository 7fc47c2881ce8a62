"""``shoulder-stability demo``: both executables over real DDS, progress, summary and CSV."""

from __future__ import annotations

import csv
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ros_support import child_env
from shoulder_ros.model import ShoulderModel

BIN = Path(sys.executable).parent


def run_demo(*args, timeout=180):
    return subprocess.run([str(BIN / 'shoulder-stability'), 'demo', *args], env=child_env(),
                          capture_output=True, text=True, timeout=timeout, check=False)


@pytest.fixture(scope='module')
def demo_run(tmp_path_factory):
    out = tmp_path_factory.mktemp('demo') / 'run.csv'
    result = run_demo('--duration', '2', '--rate', '50', '--output', str(out), '--namespace',
                      f'demo_test_{os.getpid()}')
    return result, out


def _rows(path):
    with open(path, newline='') as f:
        rows = list(csv.DictReader(f))
    return rows


def test_demo_runs_both_executables_and_summarises(demo_run):
    result, out = demo_run
    assert result.returncode == 0, result.stdout + result.stderr
    text = result.stdout
    assert 'stability_node up after' in text
    progress = [line for line in text.splitlines() if re.match(r'^\s+[\d.]+ s\s+in\s+\d+\s+out\s+\d+', line)]
    assert progress, text  # progress lines while the motion plays
    m = re.search(r'samples\s+published (\d+), processed (\d+), rejected (\d+), lost (\d+); outputs received (\d+)',
                  text)
    assert m, text
    published, processed, rejected, lost, received = map(int, m.groups())
    assert published == processed == received == 101  # 2 s at 50 Hz, both ends
    assert rejected == 0 and lost == 0
    assert re.search(r'live vs offline\s+max \|difference\| contact force 0 N, muscle forces 0 N over 101 samples',
                     text), text
    for key in ('contact force     peak', 'anterior instability', 'compute time      p50',
                'end-to-end        p50', 'through the node  p50', 'source lateness   p50', f'CSV               {out} (101 rows)'):
        assert key in text, key
    logs = [out.with_name('run.stability_node.log'), out.with_name('run.motion_source.log')]
    assert all(p.is_file() for p in logs)
    assert 'published 101 samples' in logs[1].read_text()


def test_demo_csv_holds_the_models_values_and_the_latency(demo_run):
    result, out = demo_run
    assert result.returncode == 0, result.stderr
    rows = _rows(out)
    assert len(rows) == 101
    for key in ('time_s', 'ht_elevation_deg', 'contact_N', 'force_SS_N', 'state', 'anterior_instability',
                'compute_time_us', 'stamp_ns', 'e2e_latency_ms', 'node_latency_ms', 'source_lateness_ms'):
        assert key in rows[0], key
    t = np.array([float(r['time_s']) for r in rows])
    stamps = np.array([int(r['stamp_ns']) for r in rows])
    np.testing.assert_allclose(np.diff(stamps) * 1e-9, 0.02, atol=1e-6)
    np.testing.assert_allclose(t, (stamps - stamps[0]) * 1e-9)
    e2e = np.array([float(r['e2e_latency_ms']) for r in rows])
    through = np.array([float(r['node_latency_ms']) for r in rows])
    late = np.array([float(r['source_lateness_ms']) for r in rows])
    assert np.all(np.isfinite(e2e)) and np.all(e2e > 0) and np.all(through > 0) and np.all(late >= 0)
    # stamp <= publication < receipt of the sample < receipt of its output
    np.testing.assert_array_less(late + through, e2e + 1e-6)
    compute = np.array([float(r['compute_time_us']) for r in rows])
    assert np.all(compute > 0)
    # the paper's motion, recomputed with the core's batch path from the CSV's own angles (written
    # with 9 significant digits, hence the tolerance)
    q = np.radians([[float(r[f'ht_{a}_deg']) for a in ('plane_of_elevation', 'elevation', 'axial_rotation')]
                    for r in rows])
    np.testing.assert_allclose(np.degrees(q[-1]), [0.0, 150.0, -35.0], atol=1e-6)
    batch = ShoulderModel.from_config().solve_batch(t, q)
    contact = np.array([float(r['contact_N']) for r in rows])
    np.testing.assert_allclose(contact, batch.contact_force_magnitude, rtol=1e-4, atol=1e-3)
    # the summary's numbers are the CSV's
    text = result.stdout
    peak = float(re.search(r'peak ([\d.]+) N', text).group(1))
    assert peak == pytest.approx(contact.max(), abs=0.051)
    flags = np.array([int(r['anterior_instability']) for r in rows])
    m = re.search(r'first raised at t = ([\d.]+) s \(sample (\d+)\), elevation (-?[\d.]+) deg', text)
    if flags.any():
        j = int(np.flatnonzero(flags)[0])
        assert m and int(m.group(2)) == j + 1
        assert float(m.group(1)) == pytest.approx(t[j], abs=0.006)
        assert float(m.group(3)) == pytest.approx(math.degrees(q[j, 1]), abs=0.051)
    else:
        assert 'never raised' in text


def test_demo_refuses_bad_options_with_a_message(tmp_path):
    bad = run_demo('--rate', '-5', timeout=60)
    assert bad.returncode == 2 and '--rate must be in (0, 10000]' in bad.stderr
    bad = run_demo('--namespace', 'a b', timeout=60)
    assert bad.returncode == 2 and 'namespace must be a ROS name' in bad.stderr
    missing = run_demo('--params-file', str(tmp_path / 'nope.yaml'), '--output', str(tmp_path / 'x.csv'), timeout=60)
    assert missing.returncode == 1 and 'cannot read parameters file' in missing.stderr
    assert not (tmp_path / 'x.csv').exists()
