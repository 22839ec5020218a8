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
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='sm-speed-supervisor developers',
    maintainer_email='dev@sm-speed-supervisor.invalid',
    description='The paper experiments (sm_paper, sm_analyze, sm_fleet): the batch engine, runs of the real graph, Table 1 and figures from bags; the launch files and configs that start the graph.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'sm_paper = bringup_scripts.experiments.paper:main',
            'sm_analyze = bringup_scripts.tools.analyze:main',
            'sm_fleet = bringup_scripts.experiments.fleet:main',
        ],
    },
)
