from glob import glob

from setuptools import find_packages, setup

package_name = 'sm_view'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/layouts', glob('layouts/*')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='sm-speed-supervisor developers',
    maintainer_email='dev@sm-speed-supervisor.invalid',
    description='Looking at a run: Foxglove and PlotJuggler layouts and the live Foxglove view (sm_view).',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'sm_view = sm_view.cli:main',
        ],
    },
)
