from glob import glob

from setuptools import find_packages, setup

package_name = 'srl_devices'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml', 'PROTOCOL.md']),
        ('share/' + package_name + '/config', glob('config/*')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='SRL control maintainers',
    maintainer_email='srl-control@users.noreply.github.com',
    description='Serial bridges for the SRL robots and feedback boards, LSL inlets for lab sensors.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'extra_finger_bridge = srl_devices.robot_bridges:extra_finger_main',
            'planar_xra_bridge = srl_devices.robot_bridges:planar_xra_main',
            'vipro_bridge = srl_devices.feedback_bridges:vipro_main',
            'haptic_display_bridge = srl_devices.feedback_bridges:haptic_display_main',
            'lsl_inlet = srl_devices.lsl_inlet_node:main',
            'device_emulator = srl_devices.emulator:main',
        ],
    },
)
