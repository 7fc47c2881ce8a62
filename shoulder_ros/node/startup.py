"""Start-up of the node executables: rclpy.init with a clear message instead of a traceback."""

from __future__ import annotations

import sys

import rclpy

__all__ = ["init_or_report", "help_requested"]


def init_or_report(args, node_name: str) -> bool:
    """``rclpy.init(args=args)``; on a bad ``--ros-args`` (e.g. a parameters file that is
    missing or not valid YAML) log ``cannot start: ...`` and return False."""
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy  # noqa: PLC0415

    try:
        rclpy.init(args=args)
    except _rclpy.RCLError as err:
        rclpy.logging.get_logger(node_name).fatal(f"cannot start: {str(err).strip()}")
        return False
    return True


def help_requested(args) -> bool:
    """True when ``-h`` or ``--help`` comes before any ``--ros-args`` (``args``: None = sys.argv)."""
    argv = list(sys.argv[1:] if args is None else args[1:])
    if "--ros-args" in argv:
        argv = argv[: argv.index("--ros-args")]
    return "-h" in argv or "--help" in argv
