"""One ament_python distribution providing the ROS packages of lowg rover.

``colcon build`` registers lowg_rover_sim, lowg_snn_controller and lowg_evolution in the
ament index and installs their executables under ``lib/<package>/``; ``pip install .``
gives the same code with ``lowg-*`` console scripts.
"""
from glob import glob

from setuptools import find_packages, setup

ROS_PACKAGES = ('lowg_rover_sim', 'lowg_snn_controller', 'lowg_evolution')
EXECUTABLES = {
    'lowg_evolution': ('evolve', 'evaluate', 'study'),
    'lowg_snn_controller': ('controller',),
    'lowg_rover_sim': ('sim', 'bench', 'record', 'render'),
}

#: what `python -m lowg_rover_sim.warp_physics` (the MuJoCo Warp kernel compile) imports:
#: `make venv` installs these (and GPU_REQUIRES) first, then compiles the kernels while pip
#: installs the rest
KERNEL_REQUIRES = [
    'numpy>=1.26,<3',
    'mujoco>=4.0.1,<5',  # mujoco.batch (lowg_rover_sim.physics)
    'pyyaml>=6,<7',
    'numba>=0.60,<1',
]
#: --physics warp (lowg_rover_sim.warp_physics): MuJoCo Warp; tested on 4.2.0 / 1.20.1
GPU_REQUIRES = ['mujoco-warp>=4.2,<4.3', 'warp-lang>=1.20,<1.21']

data_files = [
    ('share/ament_index/resource_index/packages', [f'resource/{p}' for p in ROS_PACKAGES]),
]
for package in ROS_PACKAGES[::-1]:  # colcon checks the last entry of package.xml: ours
    data_files.append((f'share/{package}', ['package.xml']))
    data_files.append((f'lib/{package}', [f'scripts/{package}/{e}' for e in EXECUTABLES[package]]))
data_files += [
    ('share/lowg_rover_sim/config', sorted(glob('config/*.yaml'))),
    ('share/lowg_rover_sim/config/studies', sorted(glob('config/studies/*.yaml'))),
    ('share/lowg_rover_sim/urdf', sorted(glob('urdf/*'))),
    ('share/lowg_rover_sim/launch', sorted(glob('launch/*.py'))),
]

setup(
    name='lowg_rover_sim',
    version='0.1.0',
    description='Evolving spiking controllers for a low-gravity legged rover (ROS 2, MuJoCo)',
    license='Apache-2.0',
    python_requires='>=3.10',
    packages=find_packages(include=[f'{p}*' for p in ROS_PACKAGES]),
    data_files=data_files,
    zip_safe=False,
    install_requires=KERNEL_REQUIRES + [
        'scipy>=1.11,<2',
        'gymnasium[mujoco]>=1.1,<2',
        'rosbags>=0.10,<0.12',
        'cma>=4,<5',
        'matplotlib>=3.8,<4',
        'tqdm>=4.66,<5',
        'threadpoolctl>=3.1,<4',  # one BLAS thread while evaluating (evaluation.py)
        'imageio>=2.34,<3',
        'imageio-ffmpeg>=0.5,<0.9',
    ],
    extras_require={
        'ros': ['ros-jazzy-rclpy[fastrtps]==7.1.6', 'ros-jazzy-common-interfaces>=5.3,<6'],
        # --ray (lowg_evolution.ray_evaluation): plain ray, no dashboard; tested on 2.61
        'ray': ['ray>=2.50,<2.62'],
        'gpu': GPU_REQUIRES,
        'test': ['pytest>=8,<10', 'pytest-timeout>=2.3,<3', 'pytest-xdist>=3.6,<4',
                 'ruff>=0.6,<1',
                 'colcon-common-extensions>=0.3,<0.4', 'ray>=2.50,<2.62'],
    },
    entry_points={
        'console_scripts': [
            'lowg-evolve = lowg_evolution.evolve_cli:main',
            'lowg-evaluate = lowg_evolution.evaluate_cli:main',
            'lowg-study = lowg_evolution.study.cli:main',
            'lowg-controller = lowg_snn_controller.controller_main:main',
            'lowg-sim = lowg_rover_sim.sim_main:main',
            'lowg-bench = lowg_evolution.tools.bench:main',
            'lowg-record = lowg_evolution.tools.record:main',
            'lowg-render = lowg_evolution.tools.render:main',
        ],
    },
)
