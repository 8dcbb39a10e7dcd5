from glob import glob

from setuptools import find_packages, setup

package_name = 'pt326_control'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
        # the paper's bench, the launch file's default params_file
        ('share/' + package_name + '/params', ['../params/pt326.yaml']),
    ],
    # the console's page and its vendored uPlot ship inside the package (no CDN)
    package_data={'pt326_control.console': ['static/*.html', 'static/*.js', 'static/*.css',
                                            'static/vendor/*/*']},
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='PT326 maintainers',
    maintainer_email='pt326@example.org',
    description=('Closing the loop: the controller laws and their node, setpoint profiles, the '
                 'closed-loop simulation and the main job, the report, the console and the launch '
                 'file.'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'switching_pi = pt326_control.controller_node:main',
            'setpoint_profile = pt326_control.setpoint_profile_node:main',
            'closed_loop_experiment = pt326_control.experiment:main',
            'console = pt326_control.console.cli:main',
            'report = pt326_control.report:main',
        ],
    },
)
