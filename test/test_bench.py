"""``shoulder-stability bench --quick``: every part runs and prints its figures (no timing asserted).

The figures themselves depend on the machine and its load; what is checked is that each part
ran on real inputs (the live part over real DDS with the node in its own process) and that its
figures are consistent: counts add up, the SLSQP baseline agrees with the core, the OpenSim
baseline wrote a joint reaction for every frame. The benchmarks live outside the package, in
benchmarks/ (installed as data under share/shoulder_ros/benchmarks): the command finds them in a
checkout and in an installed layout, and says what is missing when it cannot.
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from ros_support import child_env
from shoulder_ros import cli
from shoulder_ros.commands import bench
from test_packaging import _data_files

REPO = Path(__file__).resolve().parents[1]
# the benchmark modules import each other by file name, as when run as scripts
sys.path.insert(0, str(REPO / "benchmarks"))
import baselines  # noqa: E402
import core  # noqa: E402
import suite  # noqa: E402


def _finite_positive(x) -> bool:
    return isinstance(x, (int, float)) and math.isfinite(x) and x > 0


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    """One quick run of every part, as a user runs it: (exit status, stdout and stderr, JSON figures)."""
    path = tmp_path_factory.mktemp("bench") / "bench.json"
    proc = subprocess.run([sys.executable, "-m", "shoulder_ros.cli", "bench", "--quick", "--json", str(path)],
                          env=child_env(), capture_output=True, text=True, timeout=600, check=False)
    return proc.returncode, proc.stdout + proc.stderr, json.loads(path.read_text())


def test_every_part_runs_and_prints_its_figures(quick_run):
    code, out, data = quick_run
    assert code == 0, out
    assert data["errors"] == {}
    for tag in ("machine:", "[core]", "[outputs]", "[batch]", "[bag]", "[live]", "[slsqp]", "[opensim]", "[ratios]"):
        assert tag in out, tag
    for name in core.MODES:
        assert name in out
    assert "load_average" in data["machine"] and data["machine"]["cpus"] >= 1


def test_core_figures_are_consistent(quick_run):
    _, _, data = quick_run
    for name, r in data["core"].items():
        assert r["rejected"] == 0, name
        assert r["compute"]["n"] == r["samples"]
        assert _finite_positive(r["compute"]["median"]) and r["compute"]["p99"] >= r["compute"]["median"]
        assert r["process"]["median"] >= r["compute"]["median"]  # process = compute + input checks
        sh = r["shares"]
        # every sample's paper load sharing is found one way
        assert math.isclose(sh["closed_form"] + sh["active_set_no_qp"] + sh["qp_solver_paper"], 1.0, abs_tol=1e-9)
        assert sh["qp_solver_any"] >= sh["qp_solver_paper"]
        assert r["load_sharing"]["n"] == r["samples"]
    paper = data["core"]["paper, no stability demand"]
    assert paper["region"]["n"] == 0  # no mode and no demand: no extra step
    assert data["core"]["paper preset"]["region"]["n"] == data["core"]["paper preset"]["samples"]
    # the default preset (17 lines, constrained load sharing, capacity) is measured like the others
    assert data["core"]["default preset"]["compute"]["n"] == data["core"]["default preset"]["samples"]
    o = data["outputs"]
    for key in ("dicts", "cdr", "cdr_checked", "marker_dict", "marker_cdr"):
        assert _finite_positive(o[key]["median"]), key


def test_offline_throughput_counts_every_sample(quick_run):
    _, _, data = quick_run
    b, g = data["batch"], data["bag"]
    assert _finite_positive(b["samples_per_s"]) and sum(b["statuses"].values()) == b["samples"]
    assert g["processed"] + g["rejected"] == g["samples"] and g["processed"] > 0
    assert _finite_positive(g["samples_per_s"])
    assert g["messages_written"] >= 6 * g["processed"]  # six per-sample topics, plus markers and diagnostics


def test_live_run_answers_over_dds_and_accounts_for_every_sample(quick_run):
    _, _, data = quick_run
    live = data["live"]
    (run,) = live["runs"]
    assert run["published"] == 250
    assert 0 < run["answered"] <= run["published"]
    assert run["dropped"] == run["published"] - run["answered"]
    node = run["node"]
    received, processed = int(node["received"]), int(node["processed"])
    assert processed + int(node["rejected"]) == received <= run["published"]
    assert int(node["published_samples"]) == processed
    assert run["answered"] <= processed
    assert _finite_positive(run["latency"]["median"]) and run["latency"]["n"] == run["answered"]
    (relay,) = live["relay"]
    assert relay["answered"] > 0


def test_baselines_agree_with_the_core(quick_run):
    _, _, data = quick_run
    s = data["slsqp"]
    assert s["compared"] > 0
    assert s["max_force_difference_N"] < 0.5  # the same optimum, to SLSQP's tolerance
    assert _finite_positive(s["per_sample"]["median"]) and _finite_positive(s["core"]["median"])
    o = data["opensim"]
    if "skipped" in o:
        assert "opensim" in o["skipped"]
    else:
        (v,) = o["variants"].values()
        assert v["frames_written"] == o["frames"] and _finite_positive(v["per_frame_s"])
        assert o["pose_residual_rad"] < 1e-6  # the same scapula -> humerus rotation as the model's
        assert _finite_positive(data["ratios"]["opensim_glenohumeral_over_core"])
    assert _finite_positive(data["ratios"]["slsqp_over_core"])


def test_the_command_offers_every_part():
    assert bench.PARTS == suite.PARTS


def test_usage_errors(tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        cli.main(["bench", "--part", "nothing"])
    assert info.value.code == 2
    assert "invalid choice" in capsys.readouterr().err
    assert cli.main(["bench", "--quick", "--part", "batch", "--json", str(tmp_path / "no" / "b.json")]) == 2
    assert "does not exist" in capsys.readouterr().err
    with pytest.raises(ValueError, match="frames must be an integer of at least 6"):
        baselines.bench_opensim(3)
    with pytest.raises(ValueError, match="unknown benchmark part"):
        suite.run(["core", "speed"])


def test_the_command_finds_the_benchmarks_of_the_checkout():
    assert bench.benchmarks_dir() == REPO / "benchmarks"
    assert bench.benchmarks_search_paths()[0] == REPO / "benchmarks"


def test_setup_installs_every_benchmark_as_data():
    files = _data_files()["share/shoulder_ros/benchmarks"]
    assert sorted(files) == sorted(f"benchmarks/{p.name}" for p in (REPO / "benchmarks").glob("*.py"))
    assert "benchmarks/suite.py" in files and "benchmarks/_common.py" in files


def _install(prefix: Path, with_benchmarks: bool) -> Path:
    """The package and its data files in ``prefix`` as pip lays them out (no source tree beside it)."""
    site = prefix / "lib" / f"python{sys.version_info[0]}.{sys.version_info[1]}" / "site-packages"
    shutil.copytree(REPO / "shoulder_ros", site / "shoulder_ros", ignore=shutil.ignore_patterns("__pycache__"))
    share = prefix / "share" / "shoulder_ros"
    shutil.copytree(REPO / "config", share / "config")
    if with_benchmarks:
        (share / "benchmarks").mkdir(parents=True)
        for f in _data_files()["share/shoulder_ros/benchmarks"]:
            shutil.copy(REPO / f, share / "benchmarks")
    # the model files are found through the ament index of the prefix (not sys.prefix: that is the venv)
    index = prefix / "share" / "ament_index" / "resource_index" / "packages"
    index.mkdir(parents=True)
    (index / "shoulder_ros").write_text("", encoding="utf-8")
    return site


def _run_installed(tmp_path: Path, site: Path, prefix: Path, *args) -> subprocess.CompletedProcess:
    env = {k: v for k, v in child_env().items() if k not in ("PYTHONPATH", "AMENT_PREFIX_PATH")}
    env.update(PYTHONPATH=str(site), AMENT_PREFIX_PATH=str(prefix))
    code = "import sys\nfrom shoulder_ros.cli import main\nsys.exit(main(sys.argv[1:]))\n"
    return subprocess.run([sys.executable, "-c", code, "bench", *args], env=env, cwd=tmp_path, capture_output=True,
                          text=True, timeout=300, check=False)


@pytest.fixture
def no_installed_benchmarks():
    installed = Path(sys.prefix) / "share" / "shoulder_ros" / "benchmarks"
    if (installed / bench.SUITE).is_file():
        pytest.skip(f"{installed} holds installed benchmarks, which every install of this Python would find")


@pytest.mark.usefixtures("no_installed_benchmarks")
def test_an_installed_package_runs_the_benchmarks_from_its_share_folder(tmp_path):
    prefix = tmp_path / "install"
    site = _install(prefix, with_benchmarks=True)
    out = tmp_path / "batch.json"
    proc = _run_installed(tmp_path, site, prefix, "--quick", "--part", "batch", "--json", str(out))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "[batch] solve_batch of 2000 samples" in proc.stdout
    data = json.loads(out.read_text())
    assert data["errors"] == {} and sum(data["batch"]["statuses"].values()) == 2000
    # the installed package, not the checkout, found them in its share folder
    check = subprocess.run([sys.executable, "-c", "import shoulder_ros.commands.bench as b; print(b.benchmarks_dir())"],
                           env=dict(child_env(), PYTHONPATH=str(site)), cwd=tmp_path, capture_output=True, text=True,
                           check=True)
    assert check.stdout.strip() == str(prefix / "share" / "shoulder_ros" / "benchmarks")


@pytest.mark.usefixtures("no_installed_benchmarks")
def test_missing_benchmarks_are_a_clear_error(tmp_path):
    prefix = tmp_path / "install"
    site = _install(prefix, with_benchmarks=False)
    proc = _run_installed(tmp_path, site, prefix, "--quick", "--part", "batch")
    assert proc.returncode == 1, proc.stdout + proc.stderr
    err = proc.stderr
    assert "shoulder-stability bench: error: the benchmarks folder is missing: no suite.py in" in err, err
    assert str(prefix / "share" / "shoulder_ros" / "benchmarks") in err and str(site / "benchmarks") in err
    assert "Traceback" not in err
    with pytest.raises(bench.BenchmarksNotFound, match="no suite.py in .*nowhere"):
        bench.benchmarks_dir([tmp_path / "nowhere"])
