"""ament_python build script: installs the package, its config and the ament index marker."""
from glob import glob

from setuptools import find_packages
from setuptools import setup

package_name = 'exo_rmrctc'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml') + glob('config/*.eds')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='exo_rmrctc maintainers',
    maintainer_email='maintainers@exo-rmrctc.org',
    description='RMRCTC for a 7-DOF lower-limb exoskeleton: model, controllers, ROS 2 graph.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'exo-rmrctc = exo_rmrctc.cli:main',
            'trajectory_publisher = exo_rmrctc.nodes.trajectory_publisher:main',
            'model_node = exo_rmrctc.nodes.model_node:main',
            'joint_controller = exo_rmrctc.nodes.joint_controller:main',
            'plant_simulator = exo_rmrctc.nodes.plant_simulator:main',
            'recorder = exo_rmrctc.nodes.recorder:main',
            'player = exo_rmrctc.nodes.player:main',
            'live_view = exo_rmrctc.nodes.live_view:main',
            'container = exo_rmrctc.nodes.container:main',
            'canopen_driver = exo_rmrctc.nodes.canopen_driver:main',
            'drive_emulator = exo_rmrctc.nodes.drive_emulator:main',
        ],
    },
)
