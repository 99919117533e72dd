from pathlib import Path

from setuptools import find_packages, setup

package_name = 'srl_common'
#: The Panda description (URDF, meshes, licence), installed where package:// URIs resolve.
ROBOT_FILES = sorted(p for p in Path('robots').rglob('*') if p.is_file())

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        *[(f'share/{package_name}/{directory}', [str(p) for p in ROBOT_FILES if p.parent == directory])
          for directory in sorted({p.parent for p in ROBOT_FILES})],
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='SRL control maintainers',
    maintainer_email='srl-control@users.noreply.github.com',
    description='Code shared by the SRL control packages.',
    license='Apache-2.0',
    entry_points={'console_scripts': []},
)
