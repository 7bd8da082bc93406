"""An evolved genome driving the rover: observation (35,) in, efforts (13,) N m out.

The controller node's ROS-free core (thesis 4.1 architectures, 4.5 rover tasks). It runs
from a genome file and the rover's spec (:mod:`lowg_rover_sim.spec`: joint order,
effort limits, control step) alone: it imports neither mujoco, nor gymnasium, nor any
simulator module. Efforts are ``spec.action_to_effort(action)``, the product the sim
applies (the spec's limits are the MuJoCo model's ``ctrlrange``), so the same
observations give the headless run's efforts bit for bit.

Episodes: :meth:`RoverController.start_episode` puts the policy back in its initial
state; a genome accepted by :meth:`RoverController.offer_genome` takes over there, never
within an episode.
"""
from __future__ import annotations

import numpy as np

from lowg_rover_sim.spec import ACT_DIM, OBS_DIM, rover_spec, rover_task_names, RoverSpec

from .genome_file import GenomeRecord, load_genome
from .layers import padded_rows


def genome_swap_problem(record: GenomeRecord, policy) -> str | None:
    """Why a loaded genome record cannot replace the running ``policy`` (None: it can)."""
    if record.genome.shape != (policy.genome_size,):
        return (f'genome has {record.genome.size} genes, the running {policy.arch} '
                f'controller takes {policy.genome_size}')
    if record.description != policy.description():
        return (f'architecture differs from the running one ({record.description.get("arch")}'
                f' vs {policy.arch}, or other settings)')
    return None


class RoverController:
    """One genome's policy for one rover, stepped one control step at a time.

    ``record``: a loaded genome file for a rover task (``spec.rover_task_names()``) whose policy
    takes the rover's (35,) observation and gives its (13,) action; anything else raises
    ValueError (one line). ``spec``: the rover's spec (default ``rover_spec()``, from
    ``config/rover.yaml``).
    """

    def __init__(self, record: GenomeRecord, path: str = '', spec: RoverSpec | None = None):
        self.spec = spec or rover_spec()
        self.policy = record.policy()
        where = f'{path}: ' if path else ''
        if record.task not in rover_task_names() or \
                (self.policy.obs_dim, self.policy.act_dim) != (OBS_DIM, ACT_DIM):
            raise ValueError(f'{where}a genome for task {record.task!r} '
                             f'(obs {self.policy.obs_dim}, action {self.policy.act_dim}); the '
                             f'controller drives the rover ({", ".join(rover_task_names())}: '
                             f'obs {OBS_DIM}, action {ACT_DIM})')
        self.task = record.task
        self.genome_path = path
        self.params = self.policy.unpack(record.genome[None, :])
        self._pending: tuple[str, object] | None = None
        # One real row, kept padded to a whole gemm block as BatchEvaluator does (rows are
        # independent, so the padding changes nothing in row 0): the policy then never
        # re-pads its state in a step.
        self._rows = padded_rows(1)
        self._obs = np.zeros((1, self._rows, self.policy.obs_dim))
        self.state = self.policy.initial_state(1, self._rows)
        self.episodes = 0
        # compile (or load) the numba kernels now, not inside the first control step
        self.policy.step(self.params, self.state, self._obs)

    @classmethod
    def from_file(cls, path: str, spec: RoverSpec | None = None) -> 'RoverController':
        """The controller of the genome file ``path`` (GenomeFileError/ValueError: why not)."""
        return cls(load_genome(path), str(path), spec)

    @property
    def genome_pending(self) -> bool:
        """True while an accepted genome waits for the next episode start."""
        return self._pending is not None

    def offer_genome(self, path: str) -> str | None:
        """Load ``path`` to take over at the next episode start; the reason it cannot
        (one line: unreadable file, other architecture), or None when accepted."""
        from .genome_file import GenomeFileError

        try:
            record = load_genome(path)
        except GenomeFileError as error:
            return str(error)
        problem = genome_swap_problem(record, self.policy)
        if problem is not None:
            return f'{path}: {problem}'
        self._pending = (str(path), self.policy.unpack(record.genome[None, :]))
        return None

    def start_episode(self) -> str | None:
        """Back to the policy's initial state; the path of the genome that takes over now,
        if one was pending (else None)."""
        taken = None
        if self._pending is not None:
            (self.genome_path, self.params), self._pending = self._pending, None
            taken = self.genome_path
        self.state = self.policy.initial_state(1, self._rows)
        self.episodes += 1
        return taken

    def efforts(self, observation: np.ndarray) -> np.ndarray:
        """One control step: the (35,) observation -> (13,) float64 efforts, N m, in
        ``ACTUATED_JOINTS`` order. The policy's state advances."""
        self._obs[0, 0] = observation
        action, self.state = self.policy.step(self.params, self.state, self._obs)
        return self.spec.action_to_effort(action[0, :1])[0]

    def zero_efforts(self) -> np.ndarray:
        """(13,) zero efforts (the safe command with damping off: :mod:`.safety`)."""
        return np.zeros(self.spec.act_dim)
