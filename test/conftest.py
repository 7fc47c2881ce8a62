"""Shared test set-up: DDS isolation of the test session, a private rclpy context, spinning.

The environment is set here, at import time, before any test module imports rclpy, so that every
participant created by this session (and every subprocess it starts) uses a domain of its own and
discovers only peers on this machine. Concurrent test runs on one machine never see each other.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator

import pytest

import ros_support


def _session_domain_id(pid: int) -> int:
    """A ROS domain id in 1..101 derived from the process id (0 is left to interactive use)."""
    return 1 + pid % 101


os.environ.setdefault('ROS_DOMAIN_ID', str(_session_domain_id(os.getpid())))
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'


@pytest.fixture(autouse=True)
def _library_path_as_at_start() -> Iterator[None]:
    """Undo an overwrite of LD_LIBRARY_PATH by an import (see ros_support) before each test."""
    if ros_support.LIBRARY_PATH_AT_START is not None:
        os.environ['LD_LIBRARY_PATH'] = ros_support.LIBRARY_PATH_AT_START
    yield


@pytest.fixture
def ros_context() -> Iterator[object]:
    """A private, initialised rclpy Context, shut down after the test."""
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        context.try_shutdown()


@pytest.fixture
def executor(ros_context: object) -> Iterator[object]:
    """A SingleThreadedExecutor on the private context; its nodes are destroyed after the test."""
    from rclpy.executors import SingleThreadedExecutor

    executor = SingleThreadedExecutor(context=ros_context)
    try:
        yield executor
    finally:
        for node in list(executor.get_nodes()):
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown()


@pytest.fixture(name='spin_until')
def spin_until_fixture() -> Callable[..., bool]:
    """:func:`ros_support.spin_until` as a fixture."""
    return ros_support.spin_until


#: test modules whose tests start node processes or talk over DDS without the rclpy fixtures
#: (marked ``ros`` as a whole, besides every test that uses ``ros_context``)
DDS_MODULES = frozenset({'test_bag_live', 'test_demo', 'test_robust_node', 'test_robust_faults', 'test_robust_config',
                         'test_node', 'test_node_params', 'test_node_process', 'test_ros2_cli', 'test_bench',
                         'test_launch'})
#: test modules marked ``slow`` as a whole: those that take more than about 20 s on the 2-core
#: machine (the benchmark run, OpenSim, the validation page, the big-file and figure checks) and
#: the end-to-end ones that run the command line, bags or installs (seconds per test)
SLOW_MODULES = frozenset({'test_bench', 'test_validation_opensim', 'test_validation', 'test_simulate_robust',
                          'test_figures_layout', 'test_modes_figures', 'test_ros2_cli',
                          'test_simulate', 'test_bag_process', 'test_bag_batch', 'test_bag_archive', 'test_packaging',
                          'test_motion_files', 'test_derive_anatomy', 'test_bench_fast_paths',
                          'test_muscle_force_length', 'test_model_properties'})
#: single tests marked ``slow`` (module: test names, parameters included): more than about 2 s
#: each on the 2-core machine; what they check the faster tests of their modules check on fewer
#: samples or fewer cases
SLOW_TESTS = {
    'test_model_config': {'test_an_error_quotes_at_most_a_bounded_part_of_a_huge_value'},
    'test_robust_core': {'test_losses_of_an_overflowing_keep_last_queue_are_all_counted',
                         'test_losses_between_rejected_samples_are_counted_exactly',
                         'test_random_drops_rate_changes_and_catch_up_bursts_are_counted_exactly',
                         'test_a_pause_longer_than_the_session_gap_is_a_pause_not_loss',
                         'test_a_steady_every_second_loss_behind_a_queue_is_loss_not_a_new_rate',
                         'test_stream_with_any_finite_samples_loads_and_wrenches_never_fails_inside',
                         'test_any_finite_angles_rates_and_loads_over_the_whole_input_range'},
    'test_model_solve': {'test_moment_and_force_balance_and_bounds', 'test_left_shoulder_mirrors_the_right',
                         'test_adduction_demand_gives_a_finite_continuous_best_effort'},
    'test_elbow_flexion': {'test_moment_and_force_balance_with_the_elbow_flexed',
                           'test_a_left_shoulder_file_flexes_as_the_mirror_image_of_the_right',
                           'test_bag_process_reads_the_elbow_joint_as_the_stream_does',
                           'test_the_stream_reads_the_elbow_joint_and_rejects_and_counts_bad_samples'},
    'test_model_modes': {'test_penalty_weight_zero_is_paper_and_large_weight_approaches_constrained',
                         'test_polygon_is_inscribed_in_the_elliptical_region'},
    'test_model_differentiation': {'test_zero_phase_rates_have_no_delay_on_a_sinusoid',
                                   'test_batch_zero_phase_option_and_causal_default_agree_on_slow_motion'},
    'test_instability_flag': {'test_ordinary_motions_are_flagged_on_at_most_5_percent'},
    'test_robust_faults': {'test_a_killed_local_worker_has_its_bag_rerun_and_the_other_bags_complete',
                           'test_a_bag_whose_worker_dies_every_time_is_reported_failed_and_the_others_complete'},
}


def _module_markers(module: str) -> set:
    return ({'ros'} if module in DDS_MODULES else set()) | ({'slow'} if module in SLOW_MODULES else set())


def pytest_ignore_collect(collection_path, config: pytest.Config):
    """Do not even import a test module whose every test ``-m`` deselects (faster core runs).

    Only modules marked as a whole (DDS_MODULES, SLOW_MODULES) are considered, and only when the
    expression is false for the markers every test of theirs carries, whatever the other markers
    named in it are (a test may carry more, e.g. its own ``slow``).
    """
    import itertools  # noqa: PLC0415
    import re  # noqa: PLC0415

    from _pytest.mark.expression import Expression  # noqa: PLC0415

    markexpr = config.getoption('markexpr', '') or ''
    name = collection_path.name
    if not markexpr or not (name.startswith('test_') and name.endswith('.py')):
        return None
    fixed = _module_markers(name[:-3])
    if not fixed:
        return None
    try:
        expression = Expression.compile(markexpr)
    except Exception:  # noqa: BLE001 - pytest reports a bad expression itself
        return None
    others = sorted(set(re.findall(r'[A-Za-z_][A-Za-z0-9_]*', markexpr)) - {'and', 'or', 'not'} - fixed)
    if len(others) > 8:
        return None
    for values in itertools.product((False, True), repeat=len(others)):
        on = fixed | {n for n, v in zip(others, values) if v}
        if expression.evaluate(lambda mark, /, _on=on, **kwargs: mark in _on):
            return None
    return True


def pytest_collection_modifyitems(config: pytest.Config, items: list) -> None:
    """Mark DDS tests ``ros`` and long modules and tests ``slow``, so ``-m "not ros and not slow"``
    runs the core."""
    for item in items:
        module = item.module.__name__.rsplit('.', 1)[-1] if item.module is not None else ''
        if module in DDS_MODULES or 'ros_context' in getattr(item, 'fixturenames', ()):
            item.add_marker(pytest.mark.ros)
        if module in SLOW_MODULES or item.originalname in SLOW_TESTS.get(module, ()):
            item.add_marker(pytest.mark.slow)


def pytest_sessionstart(session) -> None:
    """The model's compiled stages loaded once (compiled, when their cache is stale: 20-30 s)
    before any test starts nodes or worker processes that would otherwise each wait for them."""
    from shoulder_ros.model import warm_up_presets  # noqa: PLC0415

    warm_up_presets()
