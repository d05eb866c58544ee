from setuptools import find_packages, setup

package_name = 'pp_bringup'


setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', ['launch/pp.launch.py']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='pp team',
    maintainer_email='pp@example.org',
    description=(
        'Graph files to node processes (launch, its check, process groups, warm spares, the '
        'ros2 launch twin), the closed-loop demo, the graph harness, the relay node and the '
        'pp command line, which finds its commands in the pp.commands entry points.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'pp = pp_bringup.cli:main',
            'relay = pp_bringup.relay_node:main',
        ],
        'pp.commands': [
            'demo = pp_bringup.commands.demo:add_demo_parser',
            'launch = pp_bringup.commands.launch:add_launch_parser',
            'train = pp_bringup.commands.train:add_train_parser',
            'sim = pp_bringup.commands.sim:add_sim_parser',
            'detect = pp_bringup.commands.detect:add_detect_parser',
            'calibrate = pp_bringup.commands.calibrate:add_calibrate_parser',
        ],
    },
)
