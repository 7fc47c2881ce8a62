"""ROS 2 bags without rosbag2: process, replay, record and create them in pure Python (rosbags).

* :func:`process_bag` / :func:`process_jobs` (``shoulder-stability bag process``): run the
  JointState samples of a bag through the live node's pipeline
  (:class:`~shoulder_ros.model.stream.StabilityStream`) and write a new bag with the inputs and
  every output topic of the node; optionally the per-sample CSV table.
* :func:`~shoulder_ros.bag.play.play` (``bag play``): republish a bag over DDS, paced by its
  timestamps, optionally with ``/clock``.
* :func:`~shoulder_ros.bag.record.record` (``bag record``): record live topics into a bag.
* :func:`~shoulder_ros.bag.motion.write_motion_bag` (``bag from-motion``): a JointState bag of
  a built-in or CSV motion.
* :func:`bag_info` (``bag info``): what a bag holds.

Only play and record import rclpy (inside their functions); the rest runs without ROS.
"""

from .errors import BagError, BagReadError, OutputError, TopicError
from .process import Job, ProcessOptions, ProcessSummary, plan_jobs, process_bag, process_jobs
from .reader import BagInfo, bag_info, find_bags, is_bag, open_bag

__all__ = [
    "BagError",
    "BagReadError",
    "TopicError",
    "OutputError",
    "ProcessOptions",
    "ProcessSummary",
    "Job",
    "process_bag",
    "process_jobs",
    "plan_jobs",
    "BagInfo",
    "bag_info",
    "open_bag",
    "is_bag",
    "find_bags",
]
