from setuptools import find_packages, setup

package_name = 'sm_launch'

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
    maintainer='sm-speed-supervisor developers',
    maintainer_email='dev@sm-speed-supervisor.invalid',
    description='The launcher: YAML launch files (a subset of ros2 launch), processes with death reports and /dev/shm cleanup, ROS domain allocation; sm_launch.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'sm_launch = sm_launch.cli:main',
        ],
    },
)
