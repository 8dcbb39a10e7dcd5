from setuptools import find_packages, setup

package_name = 'pt326_driver'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/udev', ['udev/70-pt326-usb1208fs.rules',
                                                 'udev/70-pt326-usb1208fs-plugdev.rules']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='PT326 maintainers',
    maintainer_email='pt326@example.org',
    description=('The bench on ROS 2 and what every node shares: the driver and calibration nodes '
                 'with their DAQ backends and interlocks, the ROS plumbing (topics, parameters, '
                 'executors, the discovery server) and rosbag2 bags (record, play, repair).'),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'driver = pt326_driver.bench.driver_node:main',
            'calibration = pt326_driver.bench.calibration_node:main',
            'record = pt326_driver.bag.record:main',
            'list_daq = pt326_driver.bench.daq_tools:list_daq_main',
            'blink_daq = pt326_driver.bench.daq_tools:blink_daq_main',
            'repair = pt326_driver.bag.repair:main',
            'discovery_server = pt326_driver.ros.discovery_server:main',
            'play = pt326_driver.bag.play:main',
        ],
    },
)
