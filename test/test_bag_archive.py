"""Archives of bags on Dask: a real LocalCluster of 2 worker processes over bags written with rosbags.

The reference for every output is the serial run, :func:`process_bag` of the same bag in this
process with a model of its own. The archive holds good bags in both storages, a bag whose every
sample is rejected and a truncated (corrupt) one; one test kills a worker process while it writes
a bag.
"""

from __future__ import annotations

import csv
import math
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

distributed = pytest.importorskip("distributed", reason="the dask engine's extra: pip install 'shoulder_ros[cluster]'")

from shoulder_ros.bag import archive  # noqa: E402
from shoulder_ros.bag.archive import SUMMARY_COLUMNS, run_archive  # noqa: E402
from shoulder_ros.bag.motion import write_motion_bag  # noqa: E402
from shoulder_ros.bag.process import ProcessOptions, plan_jobs, process_bag  # noqa: E402
from shoulder_ros.bag.writer import TEMP_PREFIX  # noqa: E402
from shoulder_ros.cli import main as cli_main  # noqa: E402
from shoulder_ros.motions import builtin_motion  # noqa: E402

from ros_support import child_env  # noqa: E402
from test_bag_process import table_rows  # noqa: E402

GOOD = ("abduction", "end_range", "short_db3")


def write_archive(folder: Path, long_s: float = 0.0) -> Path:
    """Three good bags (two mcap folders, one sqlite3), one all-rejected, one with its mcap file cut in half."""
    folder.mkdir(parents=True)
    t, q = builtin_motion("abduction", duration=1.5 + long_s, rate_hz=100.0)
    write_motion_bag(folder / "abduction", t, q)
    t, q = builtin_motion("abduction_external_rotation", duration=1.0 + long_s, rate_hz=100.0)
    write_motion_bag(folder / "end_range", t, q)
    t, q = builtin_motion("abduction", duration=0.5, rate_hz=50.0)
    write_motion_bag(folder / "short_db3", t, q, storage="sqlite3")
    q_bad = np.full((5, 3), 0.3)
    write_motion_bag(folder / "rejected", np.arange(5) * 0.01, q_bad, joint_names=["a", "b", "c"])
    t, q = builtin_motion("abduction", duration=1.0, rate_hz=100.0)
    write_motion_bag(folder / "corrupt", t, q)
    data = (folder / "corrupt" / "corrupt.mcap").read_bytes()
    (folder / "corrupt" / "corrupt.mcap").write_bytes(data[: len(data) // 2])
    return folder


@pytest.fixture(scope="module")
def cluster():
    """A real LocalCluster: 2 worker processes of one thread each, on the loopback interface."""
    from distributed import Client

    with archive.local_cluster(2) as c, Client(c, set_as_default=False) as client:
        yield c, client


@pytest.fixture(scope="module")
def bags(tmp_path_factory) -> Path:
    return write_archive(tmp_path_factory.mktemp("archive") / "sessions")


@pytest.fixture(scope="module")
def serial(bags, tmp_path_factory) -> dict:
    """name -> (output bag, table) of the serial run of each good bag."""
    out = tmp_path_factory.mktemp("serial")
    ref = {}
    for name in GOOD:
        process_bag(bags / name, out / name, csv=out / f"{name}.csv")
        ref[name] = (out / name, out / f"{name}.csv")
    return ref


def run_cli(capsys, *argv):
    code = cli_main(["bag", "process", *map(str, argv)])
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def summary_rows(out: Path) -> dict:
    with open(out / "summary.csv", newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        assert tuple(reader.fieldnames) == SUMMARY_COLUMNS
        return {Path(r["input"]).name: r for r in reader}


def contact_topic(path) -> list[tuple[int, bytes]]:
    from rosbags.rosbag2 import Reader

    with Reader(path) as r:
        conns = [c for c in r.connections if c.topic == "/glenohumeral/contact_force"]
        return [(t, bytes(raw)) for _, t, raw in r.messages(connections=conns)]


def leftovers(*folders) -> list[str]:
    return [p.name for f in folders if f.exists() for p in f.iterdir()
            if p.name.startswith(TEMP_PREFIX) or p.name.endswith(".part")]


def test_dask_archive_equals_the_serial_run_reports_failures_and_reruns_skip(cluster, bags, serial, tmp_path,
                                                                              capsys):
    c, client = cluster
    out, tables = tmp_path / "out", tmp_path / "tables"
    code, text, err = run_cli(capsys, bags, "-o", out, "--csv", tables, "--scheduler", c.scheduler_address,
                              "--no-progress")
    # exit 1: some bags failed; each failure is named with its reason, the others complete
    assert code == 1, err
    assert f"bag {bags / 'corrupt'} is unreadable (corrupt or truncated?)" in err
    assert "no sample of /joint_states in " in err and "missing_joint" in err
    assert "3 of 5 bags processed, 2 failed; summary in " in err
    assert sorted(p.name for p in out.iterdir()) == sorted(GOOD + ("summary.csv",))
    assert sorted(p.name for p in tables.iterdir()) == sorted(f"{n}.csv" for n in GOOD)
    assert leftovers(out, tables, bags) == []
    # the outputs equal the serial run's: every table row, every contact-force message
    for name in GOOD:
        ref_bag, ref_csv = serial[name]
        assert table_rows(tables / f"{name}.csv") == table_rows(ref_csv), name
        assert contact_topic(out / name) == contact_topic(ref_bag), name
    rows = summary_rows(out)
    assert set(rows) == set(GOOD) | {"rejected", "corrupt"}
    for name in GOOD:
        r, ref = rows[name], table_rows(serial[name][1])
        assert r["status"] == "ok" and r["error"] == ""
        assert int(r["samples"]) == int(r["processed"]) == len(ref) and r["rejected"] == "0" and r["lost"] == "0"
        peak = max(float(row["contact_N"]) for row in ref)
        assert math.isclose(float(r["peak_contact_force_n"]), peak, abs_tol=2e-3), (r, peak)
        unstable = sum(row["state"] == "unstable" for row in ref) / len(ref) if "state" in ref[0] else None
        if unstable is not None:
            assert math.isclose(float(r["unstable_fraction"]), unstable, abs_tol=1e-6)
        assert float(r["seconds"]) > 0 and r["worker"]
    assert rows["corrupt"]["status"] == "failed" and "is unreadable" in rows["corrupt"]["error"]
    assert rows["rejected"]["status"] == "failed" and "all 5 rejected (100 %)" in rows["rejected"]["error"]
    assert rows["rejected"]["processed"] == ""
    # 5 tasks on 2 workers: at least one worker ran two good bags on the one model it built
    workers = [rows[n]["worker"] for n in GOOD]
    assert len(set(workers)) < len(workers)
    assert set(client.run(lambda: len(archive._models)).values()) == {1}

    # a rerun skips the complete bags (outputs untouched) and tries the failed ones again
    stamps = {n: (out / n / "metadata.yaml").stat().st_mtime_ns for n in GOOD}
    code, text, err = run_cli(capsys, bags, "-o", out, "--csv", tables, "--scheduler", c.scheduler_address,
                              "--no-progress")
    assert code == 1 and "0 of 5 bags processed, 3 skipped (complete outputs exist), 2 failed" in err
    assert all(f"{n}: skipped, complete outputs exist" in text for n in GOOD)
    assert {n: (out / n / "metadata.yaml").stat().st_mtime_ns for n in GOOD} == stamps
    again = summary_rows(out)
    for name in GOOD:  # the figures of the run that made the outputs, marked skipped
        assert again[name]["status"] == "skipped"
        assert {k: v for k, v in again[name].items() if k != "status"} == \
            {k: v for k, v in rows[name].items() if k != "status"}
    # a missing table makes its bag incomplete: redone whole, the others still skipped
    (tables / "end_range.csv").unlink()
    code, text, err = run_cli(capsys, bags, "-o", out, "--csv", tables, "--scheduler", c.scheduler_address,
                              "--no-progress")
    assert code == 1 and "1 of 5 bags processed, 2 skipped" in err
    assert table_rows(tables / "end_range.csv") == table_rows(serial["end_range"][1])
    assert summary_rows(out)["end_range"]["status"] == "ok"
    # --overwrite redoes every bag
    code, text, err = run_cli(capsys, bags, "-o", out, "--csv", tables, "--scheduler", c.scheduler_address,
                              "--no-progress", "--overwrite")
    assert code == 1 and "3 of 5 bags processed, 2 failed" in err
    assert all((out / n / "metadata.yaml").stat().st_mtime_ns != stamps[n] for n in GOOD)
    assert {r["status"] for n, r in summary_rows(out).items() if n in GOOD} == {"ok"}
    assert leftovers(out, tables, bags) == []


def test_a_rerun_with_other_settings_does_not_pass_the_old_outputs_off_as_its_own(tmp_path, capsys):
    """Rerunning an archive with a new setting skipped every complete bag: the summary then
    showed the old anatomy's results as the new run's. Now each row records the key of the
    settings that made its outputs, and a rerun with other settings reports those bags."""
    from shoulder_ros.bag.archive import settings_key

    bags, out = tmp_path / "sessions", tmp_path / "out"
    bags.mkdir()
    for name, duration in (("a", 0.5), ("b", 0.3)):
        write_motion_bag(bags / name, *builtin_motion("abduction", duration=duration, rate_hz=50.0))
    code, _, err = run_cli(capsys, bags, "-o", out, "--jobs", "1", "--no-progress")
    assert code == 0, err
    first = summary_rows(out)
    key = settings_key(ProcessOptions())
    assert {r["settings"] for r in first.values()} == {key} and len(key) == 16
    stamps = {n: (out / n / "metadata.yaml").stat().st_mtime_ns for n in "ab"}
    # the same settings: skipped, the key kept
    code, text, err = run_cli(capsys, bags, "-o", out, "--jobs", "1", "--no-progress")
    assert code == 0 and "0 of 2 bags processed, 2 skipped" in err, err
    assert {r["settings"] for r in summary_rows(out).values()} == {key}
    # another setting: each bag reported, its outputs left as they are, still recorded as the old run's
    code, text, err = run_cli(capsys, bags, "-o", out, "--jobs", "1", "--no-progress", "--set", "body_mass_kg=60.0")
    other = settings_key(ProcessOptions(parameters={"body_mass_kg": 60.0}))
    assert other != key
    assert code == 1 and "0 of 2 bags processed, 2 failed" in err, err
    assert f"were made with other settings (settings {key}, this run {other}): --overwrite to redo" in err
    assert {n: (out / n / "metadata.yaml").stat().st_mtime_ns for n in "ab"} == stamps
    rows = summary_rows(out)
    assert {r["status"] for r in rows.values()} == {"failed"} and {r["settings"] for r in rows.values()} == {key}
    # ... and again (the old key is not lost by the failed rows)
    code, _, err = run_cli(capsys, bags, "-o", out, "--jobs", "1", "--no-progress", "--set", "body_mass_kg=60.0")
    assert code == 1 and "2 failed" in err
    # an edited model file is other settings too
    cfg = tmp_path / "model.yaml"
    from shoulder_ros.model.config import preset_file

    cfg.write_text(preset_file("default").read_text())
    k1 = settings_key(ProcessOptions(parameters={"model_config": str(cfg)}))
    cfg.write_text(cfg.read_text() + "\n# edited\n")
    assert settings_key(ProcessOptions(parameters={"model_config": str(cfg)})) != k1
    # --overwrite redoes them with the new settings
    code, _, err = run_cli(capsys, bags, "-o", out, "--jobs", "1", "--no-progress", "--set", "body_mass_kg=60.0",
                           "--overwrite")
    assert code == 0, err
    assert {r["settings"] for r in summary_rows(out).values()} == {other}
    assert all((out / n / "metadata.yaml").stat().st_mtime_ns != stamps[n] for n in "ab")


@pytest.mark.slow
def test_default_engine_is_a_local_cluster_and_equals_the_local_pool(bags, serial, tmp_path, capsys):
    """--engine dask without --scheduler starts its own LocalCluster; --jobs (local) gives the same bags."""
    out_dask, out_local = tmp_path / "dask", tmp_path / "local"
    code, _, err = run_cli(capsys, bags, "-o", out_dask, "--engine", "dask", "--jobs", "2", "--no-progress")
    assert code == 1 and "3 of 5 bags processed, 2 failed" in err, err
    code, _, err = run_cli(capsys, bags, "-o", out_local, "--jobs", "2", "--no-progress")
    assert code == 1 and "3 of 5 bags processed, 2 failed" in err, err
    for name in GOOD:
        ref = contact_topic(serial[name][0])
        assert contact_topic(out_dask / name) == ref == contact_topic(out_local / name)
    strip = ("seconds", "worker", "output")
    d, loc = summary_rows(out_dask), summary_rows(out_local)
    assert {n: {k: v for k, v in r.items() if k not in strip} for n, r in d.items()} == \
        {n: {k: v for k, v in r.items() if k not in strip} for n, r in loc.items()}
    assert leftovers(out_dask, out_local) == []


def _worker_pids(client) -> set[int]:
    return set(client.run(os.getpid).values())


@pytest.mark.slow
def test_a_killed_worker_has_its_bag_rerun_elsewhere_and_leaves_nothing_partial(tmp_path):
    """SIGKILL of the worker process writing a bag: the scheduler reruns the bag on another worker."""
    from distributed import Client

    bags = tmp_path / "sessions"
    bags.mkdir()
    for name in ("long_a", "long_b"):
        t, q = builtin_motion("abduction_external_rotation", duration=25.0, rate_hz=100.0)
        write_motion_bag(bags / name, t, q)
    out = tmp_path / "out"
    jobs, _ = plan_jobs([bags], out, tmp_path / "tables")
    with archive.local_cluster(2) as c, Client(c, set_as_default=False) as client:
        client.wait_for_workers(2, timeout=60)
        pids = _worker_pids(client)
        assert len(pids) == 2
        results, errors = [], []

        def run():
            try:
                results.extend(run_archive(jobs, ProcessOptions(), engine="dask", scheduler=c.scheduler_address,
                                           summary=out / "summary.csv"))
            except BaseException as err:  # noqa: BLE001 - shown by the assertion below
                errors.append(err)

        th = threading.Thread(target=run)
        th.start()
        victim, deadline = None, time.monotonic() + 60
        while victim is None and time.monotonic() < deadline and th.is_alive():
            for tmp in out.glob(TEMP_PREFIX + "*") if out.exists() else ():
                pid = int(tmp.name[len(TEMP_PREFIX):].split("-", 1)[0])
                if pid in pids and any(tmp.glob("*/*.mcap")):  # it is writing its output bag
                    victim = (pid, tmp)
                    break
            time.sleep(0.01)
        assert victim is not None, "no worker was seen writing: make the bags longer"
        os.kill(victim[0], signal.SIGKILL)
        th.join(timeout=120)
        assert not th.is_alive() and not errors, errors
    # every bag completed, the killed one on another worker process, equal to the serial run
    assert [r.status for r in results] == ["ok", "ok"], [r.error for r in results]
    assert all(r.worker.rsplit(":", 1)[1] != str(victim[0]) for r in results)
    for name in ("long_a", "long_b"):
        process_bag(bags / name, tmp_path / f"serial_{name}", csv=tmp_path / f"serial_{name}.csv")
        assert table_rows(tmp_path / "tables" / f"{name}.csv") == table_rows(tmp_path / f"serial_{name}.csv")
    # nothing partial: the dead worker's temporary folder was removed, no stray files
    assert not victim[1].exists()
    assert sorted(p.name for p in out.iterdir()) == ["long_a", "long_b", "summary.csv"]
    assert leftovers(out, tmp_path / "tables") == []
    assert {r["status"] for r in summary_rows(out).values()} == {"ok"}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_an_unreachable_scheduler_is_named_within_the_timeout(bags, tmp_path, capsys):
    address = f"tcp://127.0.0.1:{_free_port()}"
    started = time.monotonic()
    code, _, err = run_cli(capsys, bags, "-o", tmp_path / "out", "--scheduler", address, "--connect-timeout", "2",
                           "--no-progress")
    took = time.monotonic() - started
    assert code == 1 and len(err.strip().splitlines()) == 1, err
    assert f"cannot reach the Dask scheduler at {address} within 2 s" in err
    assert took < 20, took
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("argv, fragment", [
    (["--engine", "local", "--scheduler", "tcp://127.0.0.1:8786"], "--scheduler needs --engine dask"),
    (["--scheduler", "tcp://127.0.0.1:8786", "--jobs", "2"], "with --scheduler the cluster's workers are used"),
    (["--scheduler", "nonsense"], "expected tcp://HOST:PORT"),
    (["--scheduler", "http://host:8786"], "unknown protocol 'http'"),
    (["--scheduler", "tcp://host:99999"], "expected tcp://HOST:PORT"),
    (["--connect-timeout", "0"], "--connect-timeout must be a positive number of seconds"),
    (["--connect-timeout", "nan"], "--connect-timeout must be a positive number of seconds"),
])
def test_engine_options_are_validated(bags, tmp_path, capsys, argv, fragment):
    code, _, err = run_cli(capsys, bags, "-o", tmp_path / "out", "--engine", "dask", *argv) if "--engine" not in \
        argv else run_cli(capsys, bags, "-o", tmp_path / "out", *argv)
    assert code == 2 and fragment in err, err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_the_dask_engine_needs_an_archive(bags, tmp_path, capsys):
    code, _, err = run_cli(capsys, bags / "abduction", "-o", tmp_path / "out", "--engine", "dask")
    assert code == 2 and "--engine dask processes an archive" in err
    assert not (tmp_path / "out").exists()


BLOCK_DASK = """
import sys
class _NoDask:
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in ('dask', 'distributed'):
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None
sys.meta_path.insert(0, _NoDask())
from shoulder_ros.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_without_dask_the_error_says_how_to_install_it(bags, tmp_path):
    proc = subprocess.run([sys.executable, "-c", BLOCK_DASK, "bag", "process", str(bags), "-o", str(tmp_path / "out"),
                           "--engine", "dask"], env=child_env(), capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "the dask engine needs dask.distributed, which is not installed" in lines[0]
    assert "pip install 'shoulder_ros[cluster]'" in lines[0]
    assert not (tmp_path / "out").exists()
    # the local engine needs no extra
    proc = subprocess.run([sys.executable, "-c", BLOCK_DASK, "bag", "process", str(bags / "short_db3"),
                           str(bags / "end_range"), "-o", str(tmp_path / "out"), "--jobs", "1"], env=child_env(),
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "2 of 2 bags processed" in proc.stderr


def test_temporary_folders_of_other_machines_are_kept(tmp_path):
    """Workers on several machines share OUT: a dead pid of this machine's is stale, another's is not known."""
    from shoulder_ros.bag.writer import AtomicOutput, host_token

    dead = int(subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                              text=True).stdout)
    here = tmp_path / f"{TEMP_PREFIX}{dead}-{host_token()}-abc"
    other_token = "h" + ("0" * 8 if host_token() != "h" + "0" * 8 else "1" * 8)
    other = tmp_path / f"{TEMP_PREFIX}{dead}-{other_token}-abc"
    for d in (here, other):
        (d / "out").mkdir(parents=True)
    with AtomicOutput(tmp_path / "result") as out:
        assert out.path.parent.name.startswith(f"{TEMP_PREFIX}{os.getpid()}-{host_token()}-")
        out.path.mkdir()
        out.commit()
    assert not here.exists() and other.exists() and (tmp_path / "result").is_dir()


def test_a_cluster_started_with_the_dask_commands(bags, serial, tmp_path, capsys):
    """The documented set-up: `dask scheduler`, then `dask worker tcp://HOST:PORT`, then --scheduler."""
    dask_cli = Path(sys.executable).with_name("dask")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    common = dict(env=child_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    procs = [subprocess.Popen([str(dask_cli), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--dashboard-address", "127.0.0.1:0"], **common)]
    try:
        procs.append(subprocess.Popen([str(dask_cli), "worker", address, "--nworkers", "2", "--nthreads", "1",
                                       "--host", "127.0.0.1", "--dashboard-address", "127.0.0.1:0",
                                       "--local-directory", str(tmp_path / "dask-scratch")], **common))
        from distributed import Client

        with Client(address, timeout=60, set_as_default=False) as client:
            client.wait_for_workers(2, timeout=120)
        out = tmp_path / "out"
        code, text, err = run_cli(capsys, bags, "-o", out, "--scheduler", address, "--no-progress")
        assert code == 1 and "3 of 5 bags processed, 2 failed" in err, err
        for name in GOOD:
            assert contact_topic(out / name) == contact_topic(serial[name][0]), name
        assert leftovers(out) == []
    finally:
        for proc in reversed(procs):  # the workers' nanny first, then the scheduler
            if proc.poll() is None:
                proc.terminate()
                try:
                    proc.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
