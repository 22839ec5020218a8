from glob import glob

from setuptools import find_packages, setup

package_name = 'bringup_scripts'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml') + glob('config/*.xml')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.yaml')),
        ('share/' + package_name + '/layouts', glob('layouts/*')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='sm-speed-supervisor developers',
    maintainer_email='dev@sm-speed-supervisor.invalid',
    description='Bringup, MCAP recording, analysis and the paper experiments for sm-speed-supervisor.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'sm_paper = bringup_scripts.experiments.paper:main',
            'sm_record = bringup_scripts.tools.recorder:main',
            'sm_analyze = bringup_scripts.tools.analyze:main',
            'sm_replay = bringup_scripts.tools.replay:main',
            'sm_bag_recover = bringup_scripts.tools.recover:main',
            'sm_info = bringup_scripts.tools.info:main',
            'sm_view = bringup_scripts.tools.view:main',
            'sm_launch = bringup_scripts.tools.launch:main',
        ],
    },
)
