from setuptools import find_packages, setup

package_name = 'cm_dynamics'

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
    description='Characteristic-model identification and adaptive sliding-mode inner loop (eqs. 12-20), with a PID baseline.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'inner_loop = cm_dynamics.inner_loop_node:main',
        ],
    },
)
