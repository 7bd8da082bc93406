"""lowg_rover_sim: the rover in MuJoCo, its low-gravity worlds and the benchmark tasks.

ROS-free core: ``make_vec`` (a batched ``gymnasium.vector.VectorEnv``), the tasks and
the model; the ROS 2 adapter is ``sim_node``.
"""
from lowg_rover_sim.gym_env import env_id, register_envs, RoverEnv
from lowg_rover_sim.tasks import (
                                  BENCHMARK_TASKS,
                                  make_task,
                                  ROVER_TASKS,
                                  TASKS,
                                  UnknownTaskError,
                                  VARIANT_TASKS,
)
from lowg_rover_sim.vec_env import BatchedMujocoVecEnv, make_vec

register_envs()

__all__ = ['BatchedMujocoVecEnv', 'BENCHMARK_TASKS', 'env_id', 'make_task', 'make_vec',
           'register_envs', 'ROVER_TASKS', 'RoverEnv', 'TASKS', 'UnknownTaskError',
           'VARIANT_TASKS']
