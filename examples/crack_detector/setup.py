from setuptools import find_packages, setup

package_name = 'crack_detector'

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
    maintainer='gear_dyn_ros maintainers',
    maintainer_email='gear-dyn-ros@example.com',
    description='Example condition monitor: mesh-order sidebands of gear_dyn_ros DAQ data',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'detector = crack_detector.detector:main',
        ],
    },
)
