from setuptools import find_packages, setup

package_name = 'sm_ros_common'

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
    description="Robot-side helpers of the workspace's simulator and controller (markers of the arm and the path, an own-schedule spin); the supervisor does not use them.",
    license='Apache-2.0',
    entry_points={
        'console_scripts': [],
    },
)
