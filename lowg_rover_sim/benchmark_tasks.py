"""Gymnasium's v5 MuJoCo benchmarks as batched tasks (thesis 4.4: the thesis used their
v2 ancestors, which no longer install).

Each class is one ``gymnasium.make('<Name>-v5')``, registered under its task name in
:data:`lowg_rover_sim.tasks.TASK_CLASSES`, with its default arguments: the same
model file, frame skip, observation, reward terms, termination and reset noise, computed
for a batch of environments at once (``test_gymnasium_equivalence.py`` steps them against
Gymnasium itself). The vector env steps their physics as Gymnasium does (one persistent
warm start per environment, ``mj_rnePostConstraint`` where contact forces are observed:
:class:`~lowg_rover_sim.physics.ThreadedPhysics`).
"""
from pathlib import Path

import gymnasium
import mujoco
import numpy as np

from lowg_rover_sim.task_base import Task

#: the model files of Gymnasium's MuJoCo environments
ASSETS = Path(gymnasium.__file__).parent / 'envs' / 'mujoco' / 'assets'


class GymnasiumTask(Task):
    """What the three benchmarks share: the model is Gymnasium's own XML (``xml``), a new
    episode starts from the model's initial state plus noise (``initial_state``), and the
    rewarded forward position is ``qpos[0]`` unless a task says otherwise."""

    xml: str
    default_reset_noise_scale = 0.1
    ctrlrange_action_space = True

    def __init__(self):
        self.model = mujoco.MjModel.from_xml_path(str(ASSETS / self.xml))
        data = mujoco.MjData(self.model)
        self._init_qpos = data.qpos.copy()
        self._init_qvel = data.qvel.copy()

    def initial_state(self, rng, noise_scale):
        """As Gymnasium's ``reset_model``: qpos plus uniform noise in
        ``[-noise_scale, noise_scale]``, qvel plus ``noise_scale`` * standard normal noise
        (drawn in that order)."""
        qpos = self._init_qpos + rng.uniform(-noise_scale, noise_scale, self.model.nq)
        qvel = self._init_qvel + noise_scale * rng.standard_normal(self.model.nv)
        return qpos, qvel

    def forward_and_ctrl_reward(self, buf, x_before, actions):
        """Swimmer's and HalfCheetah's reward: ``forward_reward_weight`` * dx/dt and
        ``-ctrl_cost_weight * sum(action^2)``; never terminates."""
        x_velocity = (self.x_position(buf) - x_before) / self.dt_s
        terms = {
            'reward_forward': self.forward_reward_weight * x_velocity,
            'reward_ctrl': -self.ctrl_cost_weight * np.sum(np.square(actions), axis=1),
        }
        return terms, np.zeros(actions.shape[0], dtype=bool)


class SwimmerTask(GymnasiumTask):
    """``Swimmer-v5``: a three-link swimmer in a viscous fluid, moving forward along x.

    ## Action Space
    ``Box(-1, 1, (2,))``: torques (N m) on the two rotors, ``motor1_rot``, ``motor2_rot``.

    ## Observation Space
    ``(8,)``: ``qpos[2:]`` (the tip's angle, then the two rotor angles; the tip's x and y
    are left out), then all of ``qvel`` (5).

    ## Rewards
    | term           | value per control step                         |
    |----------------|------------------------------------------------|
    | reward_forward | 1 * dx/dt of ``qpos[0]`` (m/s)                 |
    | reward_ctrl    | -1e-4 * sum(action^2)                          |

    ## Starting State
    ``qpos`` and ``qvel`` of the model plus uniform noise in
    ``[-reset_noise_scale, reset_noise_scale]`` (0.1).

    ## Episode End
    Never terminates; truncated after 1000 control steps of 0.04 s (frame skip 4).
    """

    xml = 'swimmer.xml'
    frame_skip = 4
    reward_terms = ('reward_forward', 'reward_ctrl')
    forward_reward_weight = 1.0
    ctrl_cost_weight = 1e-4

    @property
    def obs_dim(self) -> int:
        return self.model.nq - 2 + self.model.nv

    def initial_state(self, rng, noise_scale):
        """Uniform noise on qpos, then on qvel (Swimmer's ``reset_model``)."""
        qpos = self._init_qpos + rng.uniform(-noise_scale, noise_scale, self.model.nq)
        qvel = self._init_qvel + rng.uniform(-noise_scale, noise_scale, self.model.nv)
        return qpos, qvel

    def observe(self, buf, rows=slice(None)):
        return np.concatenate([buf.qpos[rows][:, 2:], buf.qvel[rows]], axis=1)

    reward = GymnasiumTask.forward_and_ctrl_reward


class HalfCheetahTask(GymnasiumTask):
    """``HalfCheetah-v5``: a planar two-legged cheetah running forward along x.

    ## Action Space
    ``Box(-1, 1, (6,))``: torques (N m) on ``bthigh``, ``bshin``, ``bfoot``, ``fthigh``,
    ``fshin``, ``ffoot``.

    ## Observation Space
    ``(17,)``: ``qpos[1:]`` (8: the torso's z and angle, then the six joint angles; the
    torso's x is left out), then all of ``qvel`` (9).

    ## Rewards
    | term           | value per control step                         |
    |----------------|------------------------------------------------|
    | reward_forward | 1 * dx/dt of ``qpos[0]`` (m/s)                 |
    | reward_ctrl    | -0.1 * sum(action^2)                           |

    ## Starting State
    ``qpos`` of the model plus uniform noise in ``[-reset_noise_scale,
    reset_noise_scale]`` (0.1); ``qvel`` plus ``reset_noise_scale`` * standard normal noise.

    ## Episode End
    Never terminates; truncated after 1000 control steps of 0.05 s (frame skip 5).
    """

    xml = 'half_cheetah.xml'
    frame_skip = 5
    reward_terms = ('reward_forward', 'reward_ctrl')
    forward_reward_weight = 1.0
    ctrl_cost_weight = 0.1

    @property
    def obs_dim(self) -> int:
        return self.model.nq - 1 + self.model.nv

    def observe(self, buf, rows=slice(None)):
        return np.concatenate([buf.qpos[rows][:, 1:], buf.qvel[rows]], axis=1)

    reward = GymnasiumTask.forward_and_ctrl_reward


class AntTask(GymnasiumTask):
    """``Ant-v5``: a four-legged ant (a free torso, two links per leg) walking along x.

    ## Action Space
    ``Box(-1, 1, (8,))``: torques (N m) on the hip and ankle of each leg, in the model's
    actuator order (``hip_4``, ``angle_4``, ``hip_1``, ``angle_1``, ``hip_2``,
    ``angle_2``, ``hip_3``, ``angle_3``).

    ## Observation Space
    ``(105,)``: ``qpos[2:]`` (13: the torso's z, its orientation quaternion, the eight
    joint angles; the torso's x and y are left out), all of ``qvel`` (14), then the
    external contact forces ``cfrc_ext`` of the 13 bodies after the world (78: torque
    then force, 6 per body), each clipped to ``[-1, 1]`` (``contact_force_range``).

    ## Rewards
    | term           | value per control step                                   |
    |----------------|----------------------------------------------------------|
    | reward_forward | 1 * dx/dt of the torso's ``xpos`` (m/s)                  |
    | reward_ctrl    | -0.5 * sum(action^2)                                     |
    | reward_contact | -5e-4 * sum(clipped cfrc_ext^2)                          |
    | reward_survive | 1 while healthy, else 0 (v5: not given once unhealthy)   |

    ## Starting State
    ``qpos`` of the model plus uniform noise in ``[-reset_noise_scale,
    reset_noise_scale]`` (0.1); ``qvel`` plus ``reset_noise_scale`` * standard normal noise.

    ## Episode End
    Terminated when unhealthy: a non-finite ``qpos`` or ``qvel`` value, or the torso's z
    outside ``[0.2, 1.0]`` (``healthy_z_range``); truncated after 1000 control steps of
    0.05 s (frame skip 5).
    """

    xml = 'ant.xml'
    frame_skip = 5
    needs_cfrc_ext = True
    reward_terms = ('reward_forward', 'reward_ctrl', 'reward_contact', 'reward_survive')
    forward_reward_weight = 1
    ctrl_cost_weight = 0.5
    contact_cost_weight = 5e-4
    healthy_reward = 1.0
    healthy_z_range = (0.2, 1.0)
    contact_force_range = (-1.0, 1.0)

    @property
    def obs_dim(self) -> int:
        return self.model.nq - 2 + self.model.nv + (self.model.nbody - 1) * 6

    def observe(self, buf, rows=slice(None)):
        qpos, qvel = buf.qpos[rows], buf.qvel[rows]
        contact = np.clip(buf.cfrc_ext[rows][:, 1:], *self.contact_force_range)
        return np.concatenate([qpos[:, 2:], qvel, contact.reshape(qpos.shape[0], -1)], axis=1)

    def x_position(self, buf):
        """The torso's ``xpos`` (as Gymnasium's ``main_body``), not ``qpos[0]``."""
        return buf.main_xpos[:, 0].copy()

    def reward(self, buf, x_before, actions):
        x_velocity = (self.x_position(buf) - x_before) / self.dt_s
        n = actions.shape[0]
        state = np.concatenate([buf.qpos, buf.qvel], axis=1)
        z = buf.qpos[:, 2]
        low, high = self.healthy_z_range
        healthy = np.isfinite(state).all(axis=1) & (z >= low) & (z <= high)
        contact = np.clip(buf.cfrc_ext, *self.contact_force_range)
        terms = {
            'reward_forward': x_velocity * self.forward_reward_weight,
            'reward_ctrl': -self.ctrl_cost_weight * np.sum(np.square(actions), axis=1),
            'reward_contact': -self.contact_cost_weight * np.sum(
                np.square(contact).reshape(n, -1), axis=1),
            'reward_survive': healthy * self.healthy_reward,
        }
        return terms, ~healthy

