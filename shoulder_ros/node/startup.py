"""Start-up of the node executables: rclpy.init with a clear message instead of a traceback."""

from __future__ import annotations

import sys

import rclpy

__all__ = ["init_or_report", "help_requested", "run_node"]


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


def run_node(args, node_name: str, help_text, make_node, run) -> int:
    """The Jazzy main() idiom shared by the node executables.

    ``--help`` prints ``help_text()``; otherwise rclpy.init, ``node = make_node()``,
    ``run(node)``; Ctrl-C and an external shutdown end it cleanly (exit 0); a configuration
    error stops it with ``cannot start: ...`` (exit 2). The node is always destroyed.
    """
    from rclpy.exceptions import ParameterException  # noqa: PLC0415
    from rclpy.executors import ExternalShutdownException  # noqa: PLC0415

    from ..model.validation import ConfigError  # noqa: PLC0415

    if help_requested(args):
        print(help_text())
        return 0
    if not init_or_report(args, node_name):
        return 2
    node = None
    code = 0
    try:
        node = make_node()
        run(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ConfigError, ParameterException) as err:
        rclpy.logging.get_logger(node_name).fatal(f"cannot start: {err}")
        code = 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code
