from setuptools import find_packages, setup

package_name = 'pp_viz'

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
        'The visualization node: ball states, predictions, strike goals and the table as a '
        'visualization_msgs/MarkerArray for RViz and Foxglove (pp_viz.markers, no rclpy, '
        "and the node), and pp viz serve: the live graph to Foxglove over foxglove-sdk's "
        'WebSocket server.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'viz = pp_viz.viz_node:main',
            'viz_serve = pp_viz.serve_node:main',
        ],
        'pp.commands': [
            'viz = pp_viz.cli:add_viz_parser',
        ],
    },
)
