from setuptools import find_packages, setup

package_name = 'sm_bag'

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
    description='The rosbag2 bag format library: writes MCAP as rosbag2 does, reads any rosbag2 bag (through rosbags for sqlite3 and compressed ones), checks integrity and salvages damaged files; sm_info and sm_bag_recover. No rclpy.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'sm_info = sm_bag.cli.info:main',
            'sm_bag_recover = sm_bag.cli.recover:main',
        ],
    },
)
