"""lowg_rover_sim: the rover in MuJoCo, its low-gravity worlds and the benchmark tasks.

Layers (each imports only those above it in this list):

- ``spec``: the rover's joint order, effort limits, observation layout, topic and frame
  names; no mujoco, no gymnasium (what a controller on a real rover needs);
- the sim core: ``rover_model``, ``task_base`` (the base class), ``rover_task`` and
  ``benchmark_tasks`` (the tasks), ``tasks`` (their registry, ``make_task``), ``physics``
  and ``warp_physics`` (MuJoCo Warp, imported only for ``--physics warp``), ``vec_env``
  (``make_vec``, a batched ``gymnasium.vector.VectorEnv``), ``gym_env`` (each rover task a
  registered ``gymnasium.Env``);
- the ROS 2 adapter: ``sim_parameters`` (the node's parameter schema, no ROS; with
  ``node_parameters``, the schema type, and ``ros_parameters``, its declaration),
  ``sim_node`` (the node class), ``sim_main`` (``lowg-sim``).

Importing this package imports neither mujoco nor gymnasium: the names below load their
module on first use, and ``lowg_rover_sim.gym_env`` registers the Gymnasium ids
(``lowg/Rover-Moon-v0``, ...) when it is imported (``gym.make('lowg_rover_sim.gym_env:
lowg/Rover-Moon-v0')`` does it for you).
"""
import importlib

_LAZY = {
    'BatchedMujocoVecEnv': 'vec_env', 'make_vec': 'vec_env',
    'BENCHMARK_TASKS': 'tasks', 'make_task': 'tasks', 'TASKS': 'tasks',
    'UnknownTaskError': 'tasks',
    'ROVER_TASKS': 'spec', 'VARIANT_TASKS': 'spec',
    'env_id': 'gym_env', 'register_envs': 'gym_env', 'RoverEnv': 'gym_env',
}

_FROM_WORLDS_FILE = ('TASKS', 'ROVER_TASKS', 'VARIANT_TASKS')
"""Read from the worlds file at each use (``lowg_rover_sim.tasks``), never kept here."""

__all__ = sorted(_LAZY)


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
    value = getattr(importlib.import_module(f'{__name__}.{module}'), name)
    if name not in _FROM_WORLDS_FILE:
        globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
