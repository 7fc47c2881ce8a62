"""Subcommands of ``shoulder-stability`` (one module each; see :mod:`shoulder_ros.cli`)."""
