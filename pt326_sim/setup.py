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
    description=("The PT326 in plain Python, the base of the other packages: the paper's facts, "
                 'the simulated trainer (its parameters, plant files and families of units) and '
                 'the parameter declarations every node uses.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
        ],
    },
)
