from setuptools import find_packages, setup

package_name = 'sm_bag_transport'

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
    description='Bags and live topics: the recorder node (sm_record) and the player node (sm_replay), rosbag2-compatible.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'sm_record = sm_bag_transport.record:main',
            'sm_replay = sm_bag_transport.replay:main',
        ],
    },
)
