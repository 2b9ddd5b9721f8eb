from setuptools import find_packages, setup

package_name = 'sim_bridge'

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
    description='PyBullet plant for heavy car-like robots on rough terrain (owns /clock, lockstep), and rosbag2-compatible MCAP recording and replay.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'plant = sim_bridge.plant.node:main',
            'recorder = sim_bridge.bag_nodes.recorder:main',
            'player = sim_bridge.bag_nodes.player:main',
            'foxglove_bridge = sim_bridge.foxglove.node:main',
        ],
    },
)
