from setuptools import find_packages, setup

package_name = 'pp_bench'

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
        'Benchmarks and evaluation (pp bench, pp eval-predict), the load run, the fuzz '
        'and fault tooling, the bad-command-line cases and the layer-rule checker; not '
        'needed on a robot.'
    ),
    license='Apache-2.0',
    entry_points={
        'pp.commands': [
            'bench = pp_bench.commands:add_bench_parser',
            'eval-predict = pp_bench.eval_cli:add_eval_parser',
        ],
    },
)
