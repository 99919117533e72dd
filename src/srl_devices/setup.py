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
            'extra_finger_bridge = srl_devices.executables:extra_finger_bridge',
            'planar_xra_bridge = srl_devices.executables:planar_xra_bridge',
            'vipro_bridge = srl_devices.executables:vipro_bridge',
            'haptic_display_bridge = srl_devices.executables:haptic_display_bridge',
            'lsl_inlet = srl_devices.executables:lsl_inlet',
            'device_emulator = srl_devices.executables:device_emulator',
        ],
    },
)
