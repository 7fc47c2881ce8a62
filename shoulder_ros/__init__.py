"""shoulder_ros: live glenohumeral stability estimation from JointState streams.

Importing this package loads nothing from ROS and no numerical library; the ROS-facing modules
and the numerical core are imported explicitly where they are used.
"""

__version__ = "0.1.0"
