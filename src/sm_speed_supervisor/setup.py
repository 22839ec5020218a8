from glob import glob

from setuptools import find_packages, setup

package_name = 'sm_speed_supervisor'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='sm-speed-supervisor developers',
    maintainer_email='dev@sm-speed-supervisor.invalid',
    description='Robot-agnostic sliding-mode speed auto-regulation supervisor: watches desired and saturated joint speeds and conditions the path speed.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'sm_speed_supervisor = sm_speed_supervisor.node:main',
            'sm_speed_supervisor_managed = sm_speed_supervisor.managed_node:main',
        ],
    },
)
