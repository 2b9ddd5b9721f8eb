from setuptools import find_packages, setup

package_name = 'formation_base'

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
    description='The shared base of the formation stack: parameters, node main(), QoS, stamps, input checks and the interface constants (topics, joints, modes, the node graph).',
    license='Apache-2.0',
)
