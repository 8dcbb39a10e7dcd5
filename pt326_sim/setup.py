from setuptools import find_packages, setup

package_name = 'pt326_sim'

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
    maintainer='PT326 maintainers',
    maintainer_email='pt326@example.org',
    description='Nonlinear simulated Feedback PT326 hot-air blower (plain Python model).',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
        ],
    },
)
