from setuptools import find_packages, setup

package_name = 'leader_planner'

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
    maintainer='Formation control maintainers',
    maintainer_email='maintainers@formation-control.invalid',
    description='Reference trajectories for the formation leader: circle, straight line, waypoint routes with a speed profile.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'leader_planner = leader_planner.planner_node:main',
        ],
    },
)
