from setuptools import find_packages, setup

package_name = 'pp_bag'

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
        'The rosbag2 (MCAP) recorder and player nodes, the bag writer, recovery of a '
        'killed recording, replay with the original timing and the pp bag tools (info, '
        'export, compare, play, reindex).'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'recorder = pp_bag.recorder_node:main',
            'player = pp_bag.player_node:main',
        ],
        'pp.commands': [
            'bag = pp_bag.cli:add_bag_parser',
        ],
    },
)
