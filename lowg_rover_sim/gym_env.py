"""Each rover task as a registered single ``gymnasium.Env`` (``lowg/Rover-Moon-v0``, ...).

A thin view of a one-environment :class:`BatchedMujocoVecEnv`, so a single episode is
bit-identical to the same episode inside any batch.
"""
import gymnasium as gym
import numpy as np

from lowg_rover_sim.spec import DEFAULT_TASK, rover_task_names
from lowg_rover_sim.vec_env import make_vec


class RoverEnv(gym.Env):
    """The rover on one world; see :class:`lowg_rover_sim.rover_task.RoverTask` for the
    observation, action and reward tables.

    Keyword arguments: ``task`` (a rover task name), ``reset_noise_scale`` (float, None =
    the config's default), ``sim_config`` (a SimConfig).
    """

    metadata = {'render_modes': []}

    def __init__(self, task: str = DEFAULT_TASK, reset_noise_scale: float | None = None,
                 sim_config=None):
        self._vec = make_vec(task, 1, num_threads=1, autoreset=False,
                             reset_noise_scale=reset_noise_scale, sim_config=sim_config)
        self.observation_space = self._vec.single_observation_space
        self.action_space = self._vec.single_action_space
        self.spec_task = task

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        obs, info = self._vec.reset(seed=None if seed is None else [seed])
        return obs[0], {k: v[0] for k, v in info.items()}

    def step(self, action):
        action = np.asarray(action, dtype=np.float64)
        if action.shape != self.action_space.shape:
            raise ValueError(f'action has shape {action.shape}, expected '
                             f'{self.action_space.shape}')
        obs, reward, terminated, truncated, info = self._vec.step(action[None])
        return (obs[0], float(reward[0]), bool(terminated[0]), bool(truncated[0]),
                {k: v[0] for k, v in info.items()})

    def close(self):
        self._vec.close()


def env_id(task: str) -> str:
    """Gymnasium id of a rover task: ``moon`` -> ``lowg/Rover-Moon-v0``."""
    return 'lowg/Rover-' + ''.join(p.capitalize() for p in task.split('_')) + '-v0'


def register_envs() -> None:
    for task in rover_task_names():
        if env_id(task) not in gym.registry:
            gym.register(env_id(task), entry_point='lowg_rover_sim.gym_env:RoverEnv',
                         kwargs={'task': task}, max_episode_steps=None)


register_envs()
