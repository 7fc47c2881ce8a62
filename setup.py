"""Packaging of shoulder_ros as an ament_python package (colcon) and a pip-installable package.

ROS 2 Python packages (rclpy and the message packages) are not listed in install_requires: on a
full ROS 2 install they come from the ROS distribution, and on PyPI-only machines from
requirements/ros.txt.
"""

from glob import glob

from setuptools import find_packages, setup

package_name = 'shoulder_ros'

setup(
    name=package_name,
    version='0.1.0',
    description='Live glenohumeral stability estimation from JointState streams',
    license='Apache-2.0',
    maintainer='shoulder_ros maintainers',
    maintainer_email='shoulder-ros@example.com',
    python_requires='>=3.10',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', sorted(glob('config/*.yaml'))),
        ('share/' + package_name + '/launch', sorted(glob('launch/*.py'))),
        # Plot layouts for a processed bag or the live topics (Foxglove, PlotJuggler; docs/bags.md)
        ('share/' + package_name + '/layouts', sorted(glob('layouts/*.json') + glob('layouts/*.xml'))),
        # The interface definitions, readable at run time through shoulder_ros.interfaces
        # (rosbags registers the types from this text).
        ('share/' + package_name + '/msg_defs/msg', sorted(glob('msg_defs/msg/*.msg'))),
        # The benchmarks, outside the package (never imported by it): `shoulder-stability bench`
        # runs suite.py from here when there is no source checkout beside the package.
        ('share/' + package_name + '/benchmarks', sorted(glob('benchmarks/*.py'))),
    ],
    install_requires=[
        'numpy',
        'numba',  # the compiled per-muscle loops (shoulder_ros.model.compiled)
        'daqp',
        'scipy',
        'osqp',
        'pyyaml',
        'rosbags',
        'matplotlib',
        'pillow',
        'tqdm',
        'c3d',  # C3D marker files (shoulder_ros.motion_files)
    ],
    extras_require={
        # `bag process ARCHIVE/ --engine dask`: one task per bag on dask.distributed
        'cluster': ['dask[distributed]'],
    },
    zip_safe=False,  # shoulder_ros.interfaces reads the .msg files from the file system
    entry_points={
        'console_scripts': [
            'shoulder-stability = shoulder_ros.cli:main',
            'stability_node = shoulder_ros.node.stability_node:main',
            'motion_source = shoulder_ros.node.motion_source:main',
        ],
    },
)
