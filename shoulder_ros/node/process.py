"""Starting the node executables as child processes (no ROS import).

On a machine where ROS 2 comes from PyPI wheels, each interpreter of the venv sets its own
``LD_LIBRARY_PATH`` at start-up and marks the environment with ``_ROS_WHEELS_BOOTSTRAP_COMPLETE``
so that it does so only once. A child started with that mark and the parent's library path
would skip its own set-up (and, if the parent's library path was changed after start-up, fail
to load the ROS libraries), so both variables are removed: the child sets them up itself.
On a full ROS install (no mark) the environment is passed on unchanged, since there
``LD_LIBRARY_PATH`` comes from the sourced setup file and is needed as it is.
"""

from __future__ import annotations

import os
import sys

__all__ = ['child_env', 'python_module_command', 'BOOTSTRAP_MARK']

BOOTSTRAP_MARK = '_ROS_WHEELS_BOOTSTRAP_COMPLETE'


def child_env(base=None, **extra: str) -> dict:
    """Environment for a child process running this installation's Python."""
    env = dict(os.environ if base is None else base)
    if BOOTSTRAP_MARK in env:
        env.pop(BOOTSTRAP_MARK)
        env.pop('LD_LIBRARY_PATH', None)
    env.update(extra)
    return env


def python_module_command(module: str, *args: str) -> list:
    """``[python, -m, module, *args]`` with this process's interpreter."""
    return [sys.executable, '-m', module, *args]
