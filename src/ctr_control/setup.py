"""Build script of the ctr_control ROS 2 package (ament_python)."""
from setuptools import find_packages, setup

PACKAGE = 'ctr_control'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='CTR control maintainers',
    maintainer_email='maintainers@ctr-control.org',
    description=(
        'Teleoperation, adaptive estimation, sensor ingest and simulated robot, sensors and haptic master of the CTR stack.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'haptic_sim = ctr_control.haptic_sim_node:main',
            'sensor_ingest = ctr_control.sensor_ingest_node:main',
            'sim_robot = ctr_control.sim_robot_node:main',
            'teleop = ctr_control.teleop_node:main',
            'adaptive_estimator = ctr_control.adaptive_estimator_node:main',
            'ctr-bringup = ctr_control.bringup:main',
            'ctr-experiment = ctr_control.experiments:main',
        ],
    },
)
