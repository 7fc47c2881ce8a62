"""Support for tests that use real rclpy: spinning until a condition, environments for children."""

from __future__ import annotations

import os
import time
from collections.abc import Callable

# The venv's start-up hook sets LD_LIBRARY_PATH for each interpreter (and a guard variable that
# tells children of it to skip the hook). Some packages overwrite os.environ['LD_LIBRARY_PATH']
# when imported (opensim sets it to PATH), which would break every later child that loads ROS
# libraries with the inherited guard: the value is kept here (conftest.py imports this module
# before any test module) and restored before each test.
LIBRARY_PATH_AT_START = os.environ.get('LD_LIBRARY_PATH')
BOOTSTRAP_VARIABLES = ('_ROS_WHEELS_BOOTSTRAP_COMPLETE', 'LD_LIBRARY_PATH')


def child_env(**extra: str) -> dict[str, str]:
    """Environment for a child Python of this venv, started as from a user's shell.

    This session's ROS settings (domain, discovery range) are kept; the start-up hook's
    variables are removed, so the child sets up its library path by itself.
    """
    env = {key: value for key, value in os.environ.items() if key not in BOOTSTRAP_VARIABLES}
    env.update(extra)
    return env


def spin_until(executor: object, predicate: Callable[[], bool], timeout_sec: float = 10.0,
               step_sec: float = 0.05) -> bool:
    """Spin ``executor`` until ``predicate()`` holds or ``timeout_sec`` passes.

    Returns the last value of ``predicate()``.
    """
    deadline = time.monotonic() + timeout_sec
    while not predicate():
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            return predicate()
        executor.spin_once(timeout_sec=min(step_sec, remaining))
    return True
