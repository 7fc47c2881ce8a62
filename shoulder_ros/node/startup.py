"""Start-up and shutdown of the node executables (``stability_node``, ``motion_source``).

Start-up: ``rclpy.init`` with a clear message instead of a traceback. Shutdown: every way a
node is stopped ends with exit code 0 and no traceback:

* Ctrl-C in a terminal (SIGINT to the whole process group), also under ``ros2 run`` and
  ``ros2 launch``;
* a second SIGINT during the shutdown: ``ros2 launch`` sends one to each node after the
  terminal's own, and a user may press Ctrl-C twice. Once the shutdown has begun, SIGINT and
  SIGTERM are ignored, so they cannot interrupt ``destroy_node`` (the KeyboardInterrupt
  traceback and exit code -2 that launch would otherwise report);
* SIGTERM sent to the node's own process (rclpy turns it into an external shutdown).

``ros2 run`` and ``ros2 launch`` do not forward SIGTERM to the node (upstream behaviour): send
them SIGINT (``kill -INT``, or to the whole group ``kill -INT -- -PGID``), as a terminal does.
"""

from __future__ import annotations

import signal
import sys

import rclpy

__all__ = ["init_or_report", "help_requested", "run_node", "ignore_stop_signals"]

#: the signals a shutdown in progress ignores
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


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


def ignore_stop_signals() -> None:
    """Ignore SIGINT and SIGTERM from now on (a shutdown is under way; main thread only)."""
    for sig in STOP_SIGNALS:
        try:
            signal.signal(sig, signal.SIG_IGN)
        except ValueError:  # not the main thread: signals are not ours to handle
            return


def _shut_down(node) -> None:
    """Destroy ``node`` and shut rclpy down, immune to further SIGINT and SIGTERM.

    A signal that arrives before the handlers are ignored raises KeyboardInterrupt here; the
    shutdown then starts again (nothing has been destroyed yet at that point).
    """
    while True:
        try:
            ignore_stop_signals()
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
            # rclpy restores the signal handlers it found at init: ignore again
            ignore_stop_signals()
            return
        except KeyboardInterrupt:
            continue


def run_node(args, node_name: str, help_text, make_node, run) -> int:
    """The Jazzy main() idiom shared by the node executables.

    ``--help`` prints ``help_text()``; otherwise rclpy.init, ``node = make_node()``,
    ``run(node)``; Ctrl-C (once or twice), SIGTERM and an external shutdown end it cleanly
    (exit 0, see the module docstring); a configuration error stops it with
    ``cannot start: ...`` (exit 2). The node is always destroyed.
    """
    from rclpy.exceptions import ParameterException  # noqa: PLC0415
    from rclpy.executors import ExternalShutdownException  # noqa: PLC0415

    from ..model.validation import ConfigError  # noqa: PLC0415

    if help_requested(args):
        print(help_text())
        return 0
    try:
        if not init_or_report(args, node_name):
            return 2
    except KeyboardInterrupt:  # Ctrl-C during rclpy.init
        _shut_down(None)
        return 0
    node = None
    code = 0
    try:
        try:
            node = make_node()
            run(node)
        except (KeyboardInterrupt, ExternalShutdownException):
            ignore_stop_signals()
        except RuntimeError:
            # A stop signal that lands while rclpy's C++ layer hands over a message surfaces as a
            # RuntimeError of that conversion ("Unable to convert call argument ..."), not as
            # KeyboardInterrupt. rclpy's signal handler has shut the context down first, so a
            # context that is no longer ok means a stop, not a fault.
            if rclpy.ok():
                raise
            ignore_stop_signals()
        except (ConfigError, ParameterException) as err:
            ignore_stop_signals()
            text = str(err)  # bounded: rcutils cannot format a log line of megabytes
            text = text if len(text) <= 4000 else f"{text[:4000]}... ({len(text)} characters)"
            rclpy.logging.get_logger(node_name).fatal(f"cannot start: {text}")
            code = 2
    except KeyboardInterrupt:  # a second signal in the handler above, before it took effect
        pass
    finally:
        _shut_down(node)
    return code
