"""Public policy API: :func:`make_policy` and :func:`policy_from_description`.

``P`` = individuals (each its own genome), ``E`` = episodes sharing that genome::

    policy = make_policy('snn', obs_dim, act_dim)        # or 'rnn', 'mlp' (thesis 4.1)
    genomes = policy.init_genomes(np.random.default_rng(0), P)   # (P, G) float64
    params = policy.unpack(genomes)                      # once per episode batch
    state = policy.initial_state(P, E)                   # dict of (P, E, ...) arrays
    action, state = policy.step(params, state, obs)      # (P, E, obs_dim) -> (P, E, act_dim)
    state = policy.reset_state(state, done)              # done (P, E) bool rows -> initial

Nothing is modified in place (unless ``step`` is told it may reuse the state it is given):
``step`` and ``reset_state`` return new arrays. Observations are sanitised before use:
NaN -> 0, then clipped to ``[-obs_clip, obs_clip]`` (+-inf becomes +-obs_clip), then cast
to the network's ``common.dtype`` (float32 by default, or float64: the parameters, states
and arithmetic are in it; genomes are float64 either way); actions are float64, finite and in
``[-1, 1]`` (a NaN that an absurd genome might still produce is replaced by 0). Row
``(p, e)`` of the result depends only on genome ``p``, its own state row and observation
row, bit for bit, whatever ``P`` and ``E`` (see layers.py).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from . import dense_kernels
from .config import ControllerConfig, effective_config, to_dict, validate
from .layers import padded_rows
from .mlp import MLPNetwork
from .network import Network
from .rnn import RNNNetwork
from .snn import SNNNetwork

ARCHITECTURES: dict[str, type[Network]] = {
    'snn': SNNNetwork,
    'rnn': RNNNetwork,
    'mlp': MLPNetwork,
}
DEFAULT_ARCHITECTURE = 'snn'
"""The architecture of a run that names none (the thesis' subject)."""
DESCRIPTION_FORMAT = 'lowg_snn_controller.policy'
DESCRIPTION_VERSION = 1


@dataclass(frozen=True)
class PolicyParams:
    """Decoded genomes of ``population`` individuals (opaque to callers)."""

    arch: str
    genome_size: int
    population: int
    arrays: dict
    expanded: dict = field(default_factory=dict, compare=False, repr=False)


class Policy:
    """A controller architecture bound to observation/action sizes and settings
    (``config``: the checked settings, e.g. from :func:`~.config.effective_config`;
    :func:`make_policy` takes overrides instead)."""

    def __init__(self, arch: str, obs_dim: int, act_dim: int, config: ControllerConfig):
        if not isinstance(config, ControllerConfig):
            raise TypeError(f'config: expected a ControllerConfig, got {type(config).__name__}'
                            ' (make_policy takes a mapping of overrides)')
        if arch not in ARCHITECTURES:
            raise ValueError(f'unknown arch {arch!r} (expected one of: '
                             f'{", ".join(ARCHITECTURES)})')
        for name, value in (('obs_dim', obs_dim), ('act_dim', act_dim)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f'{name}: expected a positive int, got {value!r}')
        self.arch = arch
        self.obs_dim = int(obs_dim)
        self.act_dim = int(act_dim)
        self.config = config
        self.network = ARCHITECTURES[arch](self.obs_dim, self.act_dim, config)
        self.genome_size = self.network.layout.size
        self.layout: dict[str, slice] = dict(self.network.layout.slices)
        self._fillers: dict[tuple[int, int], dict[str, np.ndarray]] = {}
        self._checked_shapes: dict[tuple[int, int], dict[str, tuple]] = {}

    def __repr__(self):
        return (f'Policy(arch={self.arch!r}, obs_dim={self.obs_dim}, act_dim={self.act_dim}, '
                f'genome_size={self.genome_size})')

    def description(self) -> dict:
        """JSON-serialisable dict that rebuilds this policy (:func:`policy_from_description`):
        the sizes and, as plain dicts (:func:`~.config.to_dict`), the settings it uses,
        ``common``, its architecture's section and, for the SNN, its neuron model's."""
        config = self.config
        sections = {'common': to_dict(config.common),
                    self.arch: to_dict(getattr(config, self.arch))}
        if self.arch == 'snn':
            sections['neurons'] = {config.snn.neuron_model: to_dict(config.neuron_settings)}
        return {
            'format': DESCRIPTION_FORMAT,
            'version': DESCRIPTION_VERSION,
            'arch': self.arch,
            'obs_dim': self.obs_dim,
            'act_dim': self.act_dim,
            'genome_size': self.genome_size,
            'config': sections,
        }

    def init_genomes(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``(n, genome_size)`` float64 initial genomes (ranges: genome.py, controllers.yaml)."""
        return self.network.layout.init_genomes(rng, n)

    def unpack(self, genomes: np.ndarray) -> PolicyParams:
        """Decode ``(P, genome_size)`` genomes (a single ``(genome_size,)`` one gives P = 1)."""
        genomes = np.asarray(genomes, dtype=np.float64)
        if genomes.ndim == 1:
            genomes = genomes[None, :]
        arrays = self.network.prepare(self.network.layout.unpack(genomes))
        return PolicyParams(self.arch, self.genome_size, genomes.shape[0], arrays)

    def initial_state(self, population: int, episodes: int) -> dict[str, np.ndarray]:
        """Episode-start state: dict of arrays with leading axes ``(P, E)``."""
        return self.network.initial_state(int(population), int(episodes))

    def _check_state(self, state: Mapping, population: int, episodes: int):
        if self._checked_shapes.get((population, episodes)) == {
                name: np.shape(value) for name, value in state.items()}:
            return  # the shapes of the last good state of this batch: the common case
        expected = self.network.state_shapes()
        if set(state) != set(expected):
            raise ValueError(
                f'state: expected keys {sorted(expected)}, got {sorted(state)}')
        for name, shape in expected.items():
            if np.shape(state[name]) != (population, episodes) + shape:
                raise ValueError(
                    f'state[{name!r}]: expected shape {(population, episodes) + shape}, '
                    f'got {np.shape(state[name])}')
        if len(self._checked_shapes) > 8:
            self._checked_shapes.clear()
        self._checked_shapes[(population, episodes)] = {
            name: np.shape(value) for name, value in state.items()}

    def step(self, params: PolicyParams, state: Mapping, obs: np.ndarray, *,
             reuse_state: bool = False):
        """One control step: ``obs (P, E, obs_dim)`` -> ``(action (P, E, act_dim), state)``.

        ``reuse_state=True``: the caller gives ``state`` up, and the step may write the new
        state into its arrays (the SNN does: a batch's state then stays in the same memory,
        which costs the step less than filling new arrays). Use only the returned state
        afterwards; the bits are those of a pure step.
        """
        if not isinstance(params, PolicyParams) or params.arch != self.arch \
                or params.genome_size != self.genome_size:
            raise ValueError("params: expected the result of this policy's unpack()")
        obs = np.asarray(obs, dtype=np.float64)
        if obs.ndim != 3 or obs.shape[0] != params.population or obs.shape[2] != self.obs_dim:
            raise ValueError(
                f'obs: expected shape ({params.population}, E, {self.obs_dim}), '
                f'got {obs.shape}')
        population, episodes = obs.shape[:2]
        self._check_state(state, population, episodes)
        obs = self._sanitized(obs)
        rows = padded_rows(episodes)
        if rows != episodes:  # fixed gemm block size, see layers.py
            filler = self._filler(population, rows - episodes)
            state = {k: np.concatenate([v, filler[k]], axis=1) for k, v in state.items()}
            obs = np.concatenate(
                [obs, np.zeros((population, rows - episodes, self.obs_dim), obs.dtype)],
                axis=1)
        arrays = self.network.expand(params.arrays, rows, params.expanded)
        action, new_state = self.network.step(arrays, state, obs,
                                              reuse_state and rows == episodes)
        action = action[:, :episodes]
        if not np.isfinite(action.sum()):  # an absurd genome: NaN -> 0, +-inf -> +-1
            action = np.nan_to_num(action, nan=0.0)
        action = np.minimum(np.maximum(action, -1.0), 1.0).astype(np.float64, copy=False)
        if rows != episodes:
            new_state = {k: v[:, :episodes] for k, v in new_state.items()}
        return action, new_state

    def _sanitized(self, obs: np.ndarray) -> np.ndarray:
        """A new array of the network's dtype: NaN -> 0, then clipped to
        ``[-obs_clip, obs_clip]`` (+-inf -> +-obs_clip); one compiled pass
        (``dense_kernels.sanitize``)."""
        obs = np.ascontiguousarray(obs)
        out = np.empty(obs.shape, dtype=self.network.dtype)
        dense_kernels.sanitize(obs.reshape(-1), self.config.common.obs_clip,
                               out.reshape(-1))
        return out

    def _filler(self, population: int, rows: int) -> dict[str, np.ndarray]:
        """Initial-state rows used as padding (cached; only ever read)."""
        key = (population, rows)
        if key not in self._fillers:
            if len(self._fillers) > 8:
                self._fillers.clear()
            self._fillers[key] = self.network.initial_state(population, rows)
        return self._fillers[key]

    def reset_state(self, state: Mapping, mask: np.ndarray) -> dict[str, np.ndarray]:
        """New state with the rows where ``mask (P, E)`` is True back at the initial state."""
        mask = np.asarray(mask, dtype=bool)
        if mask.ndim != 2:
            raise ValueError(f'mask: expected shape (P, E), got {mask.shape}')
        population, episodes = mask.shape
        self._check_state(state, population, episodes)
        initial = self.network.initial_state(population, episodes)
        reset = {}
        for name, value in state.items():
            row_mask = mask.reshape(mask.shape + (1,) * (np.ndim(value) - 2))
            reset[name] = np.where(row_mask, initial[name], value)
        return reset


class RowController:
    """``P`` genomes driving ``P * E`` rows of a vector env, individual-major (row ``p * E +
    e`` is individual ``p`` on its episode ``e``), as the evaluator and ``lowg-bench`` lay
    them out. The controllers compute in blocks of ``GEMM_BLOCK_ROWS`` episodes
    (batch-invariant BLAS): the episode axis is kept padded here, which spares the policy
    re-padding every step, and the state is updated in place (``reuse_state``). Rows are
    independent, so the padding rows change nothing in the real ones."""

    def __init__(self, policy: Policy, genomes: np.ndarray, episodes: int):
        self.policy, self.episodes = policy, int(episodes)
        self.params = policy.unpack(genomes)
        rows = padded_rows(self.episodes)
        self.state = policy.initial_state(self.params.population, rows)
        self._obs = np.zeros((self.params.population, rows, policy.obs_dim))

    def act(self, obs: np.ndarray) -> np.ndarray:
        """``obs (P * E, obs_dim)`` -> actions ``(P * E, act_dim)``; the state moves on."""
        population, episodes = self.params.population, self.episodes
        self._obs[:, :episodes] = obs.reshape(population, episodes, -1)
        action, self.state = self.policy.step(self.params, self.state, self._obs,
                                              reuse_state=True)
        return action[:, :episodes].reshape(population * episodes, -1)


def make_policy(arch: str, obs_dim: int, act_dim: int, config: Mapping | None = None) -> Policy:
    """Build a policy; ``config`` overrides controllers.yaml (same nested layout as the file).

    Raises ValueError for an unknown arch, bad sizes or an invalid config (one line).
    """
    return Policy(arch, obs_dim, act_dim, effective_config(config))


def policy_from_description(description: Mapping) -> Policy:
    """Rebuild the policy a :meth:`Policy.description` came from (ValueError if invalid)."""
    if not isinstance(description, Mapping):
        raise ValueError(f'description: expected a mapping, got {type(description).__name__}')
    if description.get('format') != DESCRIPTION_FORMAT:
        raise ValueError(f'description: format is not {DESCRIPTION_FORMAT!r}')
    if description.get('version') != DESCRIPTION_VERSION:
        raise ValueError(
            f'description: unknown version {description.get("version")!r} '
            f'(expected {DESCRIPTION_VERSION})')
    missing = [k for k in ('arch', 'obs_dim', 'act_dim', 'genome_size', 'config')
               if k not in description]
    if missing:
        raise ValueError(f'description: missing keys {missing}')
    config = description['config']
    if isinstance(config, Mapping) and isinstance(config.get('common'), Mapping) \
            and 'dtype' not in config['common']:
        # written before common.dtype existed: those networks ran in float64
        config = {**config, 'common': {**config['common'], 'dtype': 'float64'}}
    # over the dataclass defaults (not controllers.yaml): a key the description lacks is
    # a setting newer than its file, whose default is what that file's policy ran with
    policy = Policy(description['arch'], description['obs_dim'], description['act_dim'],
                    validate(config))
    if policy.genome_size != description['genome_size']:
        raise ValueError(
            f'description: genome_size {description["genome_size"]!r} does not match the '
            f'architecture ({policy.genome_size})')
    return policy
