from setuptools import find_packages, setup

package_name = 'pt326_identification'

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
    description=("From a bench's data to its controller: the calibration fit, identification (the "
                 'experiment, the models and their fit), tuning, and commissioning a bench in one '
                 'command.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'fit_calibration = pt326_identification.calibration.fit_calibration:main',
            'identify = pt326_identification.identification.identify:main',
            'tune = pt326_identification.tuning.tune:main',
            'step_test = pt326_identification.identification.step_test:main',
            'input_staircase = pt326_identification.identification.staircase_node:main',
            'commission = pt326_identification.commissioning.commission:main',
        ],
    },
)
