from glob import glob

from setuptools import find_packages, setup

package_name = 'gear_dyn_ros'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/foxglove', glob('foxglove/*.json')),
        ('share/' + package_name + '/config/scenarios', glob('config/scenarios/*.yaml')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.xml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='gear_dyn_ros maintainers',
    maintainer_email='gear-dyn-ros@example.com',
    description='Spiral bevel gear pair nonlinear dynamics: ROS 2 sim node, MCAP, analysis',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'sim = gear_dyn_ros.cli.sim:main',
            'replay = gear_dyn_ros.cli.replay:main',
            'recover = gear_dyn_ros.cli.recover:main',
            'analyze = gear_dyn_ros.cli.analyze:main',
            'bifurcation = gear_dyn_ros.cli.bifurcation:main',
            'atlas = gear_dyn_ros.cli.atlas:main',
            'reproduce = gear_dyn_ros.cli.reproduce:main',
            'describe = gear_dyn_ros.cli.describe:main',
            'scenario = gear_dyn_ros.cli.scenario:main',
        ],
        # The fixtures of gear_dyn_ros.testing in every pytest run where the package is
        # installed (docs/howto/test-your-stack.md).
        'pytest11': [
            'gear_dyn_ros.testing = gear_dyn_ros.testing',
        ],
    },
)
