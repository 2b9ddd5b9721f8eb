from setuptools import find_packages, setup

package_name = 'formation_kinematics'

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
    description='Virtual robot (eq. 1) and Lyapunov kinematic controller (eqs. 3-8) for leader-follower formations of car-like robots.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'virtual_robot = formation_kinematics.virtual_robot_node:main',
            'kinematic_controller = formation_kinematics.kinematic_controller_node:main',
        ],
    },
)
