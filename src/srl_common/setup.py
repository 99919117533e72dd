from setuptools import find_packages, setup

package_name = 'srl_common'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='SRL control maintainers',
    maintainer_email='srl-control@users.noreply.github.com',
    description='Code shared by the SRL control packages.',
    license='Apache-2.0',
    entry_points={'console_scripts': []},
)
