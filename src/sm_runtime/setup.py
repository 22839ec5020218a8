from setuptools import find_packages, setup

package_name = 'sm_runtime'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['fastdds_profile.xml', 'fastdds_udp_profile.xml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='sm-speed-supervisor developers',
    maintainer_email='dev@sm-speed-supervisor.invalid',
    description="The node runtime every process of the workspace runs on: start and stop (signals, rclpy's context, exit codes), the parameter spec and params-file checks, QoS, stamps and per-sample stream I/O, the start barrier, input checks and stale handling, the Fast DDS profiles.",
    license='Apache-2.0',
    entry_points={
        'console_scripts': [],
    },
)
