from setuptools import find_packages, setup

package_name = 'pp_racket'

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
        'The racket planner: cascade network (paper 004), locally weighted regression (its '
        'baseline) and physics (paper 003) planners turning a predicted strike and a '
        'landing target into the racket pose and velocity, and the planner node that '
        'publishes them as strike goals (with the standard PoseStamped/TwistStamped pair), '
        'signed when given a key, and the guard node that forwards to a driver only the '
        'goals that verify.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'planner = pp_racket.planner_node:main',
            'guard = pp_racket.guard_node:main',
        ],
        'pp.commands': [
            'auth = pp_racket.auth_cli:add_auth_parser',
        ],
    },
)
