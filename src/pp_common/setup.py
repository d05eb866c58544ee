import os

from setuptools import find_packages, setup

package_name = 'pp_common'


def config_files():
    """The repository's config/ installed as share/pp_common/config (the ament share
    directory, where pp_common.config looks in an installed workspace)."""
    root = os.path.join('..', '..', 'config')
    out = []
    for folder, _, files in sorted(os.walk(root)):
        if files:
            rel = os.path.relpath(folder, root)
            dest = os.path.normpath(os.path.join('share', package_name, 'config', rel))
            out.append((dest, sorted(os.path.join(folder, f) for f in files)))
    return out


setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ] + config_files(),
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='pp team',
    maintainer_email='pp@example.org',
    description=(
        'Plumbing shared by the pp node packages: config-file lookup, time stamps, QoS '
        'profiles, parameters from config dataclasses, the node main(), model files, strict '
        'JSON, private ROS domains; installs config/.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
        ],
    },
)
