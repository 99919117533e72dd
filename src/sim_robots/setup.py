from glob import glob

from setuptools import find_packages, setup

package_name = 'sim_robots'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/urdf', glob('urdf/*.urdf')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='SRL control maintainers',
    maintainer_email='srl-control@users.noreply.github.com',
    description='Simulated robots that consume the shared command.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'extra_finger = sim_robots.executables:extra_finger',
            'planar_xra = sim_robots.executables:planar_xra',
            'panda = sim_robots.executables:panda',
            'command_mux = sim_robots.executables:command_mux',
        ],
    },
)
