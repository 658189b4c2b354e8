"""Packaging for delta_balance, laid out as `ros2 pkg create --build-type ament_python`."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'delta_balance'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages',
            ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml') + glob('config/*.json')),
    ],
    install_requires=[
        'numpy',
        'scipy',
        'pyyaml',
        'matplotlib',
        'pillow',
        'pybullet',
        'rosbags',
    ],
    zip_safe=True,
    maintainer='delta_balance developers',
    maintainer_email='delta-balance@example.com',
    description='Delta robot ball balancing: kinematics, planning, simulation and ROS 2 nodes.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'planner_node = delta_balance.nodes.planner_node:main',
            'sim_node = delta_balance.nodes.sim_node:main',
            'monitor_node = delta_balance.nodes.monitor_node:main',
            'delta-balance = delta_balance.cli:main',
        ],
    },
)
