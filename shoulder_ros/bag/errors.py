"""Errors of the bag tools: one line each, naming the bag, topic or path at fault."""

from __future__ import annotations

__all__ = ["BagError", "BagReadError", "TopicError", "OutputError"]


class BagError(Exception):
    """A bag cannot be processed, played or recorded; the message says why in one line."""


class BagReadError(BagError):
    """A bag is missing, not a ROS 2 bag, truncated or otherwise corrupt."""


class TopicError(BagError):
    """A required topic is missing from a bag, or a topic has an unexpected message type."""


class OutputError(BagError):
    """The output exists (and overwriting was not asked for) or cannot be written."""
