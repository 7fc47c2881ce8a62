"""The ROS 2 side of shoulder_ros: the ``stability_node`` and ``motion_source`` executables.

Modules here import rclpy (except :mod:`.params`, plain data); the numerical core in
:mod:`shoulder_ros.model` never does. :mod:`.messages` fills rclpy messages from the plain
dictionaries of :mod:`shoulder_ros.outputs`.
"""
