"""Build script of the ctr_hw_can ROS 2 package (ament_python)."""
from setuptools import find_packages, setup

PACKAGE = 'ctr_hw_can'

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
        'CAN-bus motor driver (python-can, CANopen CiA 402) and simulated amplifiers for the CTR stack.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'can_motor_driver = ctr_hw_can.entry_points:can_motor_driver',
            'sim_amplifier = ctr_hw_can.entry_points:sim_amplifier',
            'ctr-hw-can = ctr_hw_can.cli:main',
        ],
    },
)
