from glob import glob

from setuptools import find_packages, setup

package_name = 'srl_bringup'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/graphs', glob('graphs/*.yaml')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
        # The umbrella command: colcon's setup.bash puts <prefix>/bin on PATH.
        ('bin', ['scripts/srl']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='SRL control maintainers',
    maintainer_email='srl-control@users.noreply.github.com',
    description='Bring-up of the SRL control workspace: graphs, the demo, tools and evaluation.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'command_echo = srl_bringup.executables:command_echo',
            'gaze_breath_markers = srl_bringup.executables:gaze_breath_markers',
            'demo = srl_bringup.executables:demo',
            'play = srl_bringup.executables:play',
            'record = srl_bringup.executables:record',
            'run_graph = srl_bringup.executables:run_graph',
            'offline = srl_bringup.executables:offline',
            'evaluate = srl_bringup.executables:evaluate',
            'generate = srl_bringup.executables:generate',
            'calibrate = srl_bringup.executables:calibrate',
        ],
    },
)
