"""run_node (node/startup.py): a stop signal that interrupts rclpy's hand-over of a message.

A SIGINT that lands while rclpy's C++ layer converts a taken message to Python surfaces as a
RuntimeError of that conversion, after rclpy's signal handler has shut the context down. It is
a stop (exit 0, no traceback); a RuntimeError with the context still up is a fault and is
raised. Each case runs in a child process: run_node ignores SIGINT and SIGTERM once it stops,
which must not happen to the test process.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

_CHILD = textwrap.dedent("""
    import sys
    import rclpy
    from shoulder_ros.node.startup import run_node

    shut_down_first = sys.argv[1] == "signal"

    def run(node):
        if shut_down_first:  # what rclpy's SIGINT handler does before the conversion fails
            rclpy.shutdown()
        raise RuntimeError("Unable to convert call argument '0' to Python object")

    sys.exit(run_node([], "startup_probe", lambda: "help", lambda: None, run))
""")


def _child(case: str):
    return subprocess.run([sys.executable, "-c", _CHILD, case], capture_output=True, text=True, timeout=60)


def test_a_conversion_error_after_a_stop_signal_ends_cleanly():
    r = _child("signal")
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr and "Traceback" not in r.stdout


def test_a_conversion_error_with_the_context_up_is_raised():
    r = _child("fault")
    assert r.returncode != 0
    assert "RuntimeError: Unable to convert call argument" in r.stderr
