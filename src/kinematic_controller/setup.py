from glob import glob

from setuptools import find_packages, setup

package_name = 'kinematic_controller'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='sm-speed-supervisor developers',
    maintainer_email='dev@sm-speed-supervisor.invalid',
    description='2-DOF workspace kinematic path-tracking controller with the modified Jacobian inverse and joint-speed saturation stages.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'kinematic_controller = kinematic_controller.node:main',
        ],
    },
)
