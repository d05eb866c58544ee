from setuptools import find_packages, setup

package_name = 'pp_vision'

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
    maintainer='pp team',
    maintainer_email='pp@example.org',
    description=(
        'Per-camera coloured-ball detection with ROI tracking, camera model and rig '
        'loader, and multi-camera fusion into a 3D ball state.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'detector = pp_vision.detector_node:main',
            'fusion = pp_vision.fusion_node:main',
            'rig = pp_vision.rig_node:main',
        ],
    },
)
