"""The configuration of an evolution run (thesis 4.4, 4.5), checked once at load.

:class:`RunConfig` holds every default (the thesis protocol); a run preset
(``config/evolve_quick.yaml``, ``config/evolve_thesis.yaml``, a run's own ``config.yaml``)
and the command-line flags override it. :func:`load_run_config` reads them with
:mod:`lowg_rover_sim.base.typed_config`: an unknown key (the valid ones listed), a duplicate
key, a value of the wrong type (``early_stop: "false"``, ``steps: true``) or range is
refused with one line naming the file and the key; ``controller`` is checked against the
controller settings at load too (``hyper`` by the optimizer, before any work).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from lowg_evolution import optimizers
from lowg_rover_sim import task_definition
from lowg_rover_sim.base.typed_config import (
    check_at_least,
    check_in,
    check_types,
    ConfigError,
    from_mapping,
    invalid,
    read_yaml,
)
from lowg_rover_sim.config import DEFAULT_FITNESS, PHYSICS
from lowg_rover_sim.spec import DEFAULT_TASK
from lowg_rover_sim.task_definition import TaskDefinition
from lowg_rover_sim.tasks import BENCHMARK_TASKS, task_names
from lowg_rover_sim.warp_physics import parse_device
from lowg_snn_controller.config import effective_config
from lowg_snn_controller.policy import ARCHITECTURES, DEFAULT_ARCHITECTURE

__all__ = ['ConfigError', 'load_run_config', 'RunConfig']


def __getattr__(name: str):
    """``ARCHS`` (the controllers' registry, ``lowg_snn_controller.policy``) and ``ALGOS``
    (the optimizers' registry, :func:`lowg_evolution.optimizers.names`), at the time of
    use: no list of names is typed here."""
    if name == 'ARCHS':
        return tuple(ARCHITECTURES)
    if name == 'ALGOS':
        return optimizers.names()
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')


def _one_of(names) -> str:
    return 'one of ' + ', '.join(repr(n) for n in names)


@dataclass(frozen=True)
class RunConfig:
    """One evolution run (thesis 4.4, 4.5). Defaults are the thesis protocol."""

    task: str = DEFAULT_TASK
    """The task: a rover world of ``config/worlds.yaml`` (or a variant) or a benchmark."""
    arch: str = DEFAULT_ARCHITECTURE
    """The controller architecture (thesis 4.1; ``lowg_snn_controller.policy``'s registry)."""
    algo: str = optimizers.DEFAULT_OPTIMIZER
    """The optimizer (thesis 3.1: ga, nes, de; cmaes is not in the thesis; the registry of
    ``lowg_evolution.optimizers``)."""
    generations: int = 500
    """Generations to run (thesis: 500 on the low-g worlds, 400 on the benchmarks)."""
    population: int = 100
    """Individuals per generation (thesis: 100), >= 2."""
    episodes: int = 15
    """Episodes averaged into a new individual's fitness (thesis: 15)."""
    epoch: int = 100
    """Generations between whole-population re-tests (thesis: 100)."""
    retest_episodes: int = 30
    """Episodes of an epoch re-test (and of the NES centre) (thesis: 30)."""
    final_episodes: int = 100
    """Episodes of the best individual's final test, whose median is reported (thesis:
    100)."""
    early_stop: bool = True
    """Stop when an epoch does not raise the re-tested best."""
    seed: int = 0
    """Seed of the optimizer, the initial genomes and the episodes, >= 0."""
    threads: int | None = None
    """Physics threads (null: all cores); results do not depend on it."""
    steps: int | None = None
    """Episode length cap in control steps (null: the task's, 1000)."""
    reset_noise_scale: float | None = None
    """Initial-state noise scale in [0, 10) (null: the task's default)."""
    fitness: str = DEFAULT_FITNESS
    """The fitness regime (``config/worlds.yaml``'s ``fitness`` section: ``default``,
    ``thesis``, ``walk``): the reward weights and rover physics the run is evolved on."""
    reward: dict[str, Any] = field(default_factory=dict)
    """Overrides of the reward weights over the regime's (``RewardConfig`` fields:
    forward_weight, energy_weight_earth, impact_weight_earth, impact_threshold_n_earth,
    survival_reward)."""
    rover: dict[str, Any] = field(default_factory=dict)
    """Overrides of the rover's physics over the regime's (``SimConfig`` fields, e.g.
    leg_stiffness_nm_per_rad, leg_damping_nms_per_rad, friction)."""
    hyper: dict[str, Any] = field(default_factory=dict)
    """Overrides of the optimizer's hyperparameters (fields of the algorithm's ``*Hyper``
    dataclass, e.g. de's F, Cr, couples, base), checked at load; empty: the thesis' values
    (4.3)."""
    controller: dict[str, Any] = field(default_factory=dict)
    """Overrides of ``controllers.yaml`` (same nested layout), checked at load."""
    physics: str = PHYSICS[0]
    """The physics the generations are evaluated on: ``mujoco`` (MuJoCo C, the reference)
    or ``warp`` (MuJoCo Warp, float32, the ``gpu`` extra; rover tasks). The final test runs
    on MuJoCo C either way."""
    device: str | None = None
    """With ``physics: warp``: ``cpu`` (Warp's CPU device, for tests: slower than MuJoCo
    C), ``cuda`` or ``cuda:N`` (null: cpu); results do not depend on it beyond float32
    rounding."""

    def __post_init__(self):
        check_types(self)
        tasks = task_names()
        if self.task not in tasks:
            raise invalid('task', 'one of ' + ', '.join(tasks), self.task)
        if self.arch not in ARCHITECTURES:
            raise invalid('arch', _one_of(ARCHITECTURES), self.arch)
        if self.algo not in optimizers.names():
            raise invalid('algo', _one_of(optimizers.names()), self.algo)
        check_at_least(self, 1, 'generations', 'episodes', 'epoch', 'retest_episodes',
                       'final_episodes', 'threads', 'steps')
        check_at_least(self, 2, 'population')
        check_at_least(self, 0, 'seed')
        check_in(self, 'reset_noise_scale', 0.0, 10.0)
        if self.physics not in PHYSICS:
            raise invalid('physics', _one_of(PHYSICS), self.physics)
        if self.device is not None:
            try:
                parse_device(self.device)
            except ValueError:
                raise invalid('device', "'cpu', 'cuda' or 'cuda:N'", self.device) from None
            if self.physics != 'warp':
                raise invalid('device', 'null unless physics is warp (MuJoCo C runs on the '
                              'CPU)', self.device)
        if self.physics == 'warp' and self.task in BENCHMARK_TASKS:
            raise invalid('physics', "'mujoco' for a benchmark task (warp steps the rover "
                          'worlds)', self.physics)
        task_definition.check(self.task_definition(),
                              rover_task=self.task not in BENCHMARK_TASKS)
        effective_config(self.controller, key='controller')
        try:
            self.hyper_config()
        except ConfigError as error:
            raise ConfigError(f'hyper: {error}') from None

    def hyper_config(self):
        """The optimizer's hyperparameters, typed: its ``*Hyper`` dataclass with
        :attr:`hyper` over the defaults (ConfigError, one line, for a bad one)."""
        return optimizers.build_hyper(optimizers.hyper_class(self.algo), self.algo,
                                      dict(self.hyper))

    def task_definition(self) -> TaskDefinition:
        """The task this run evolves on: its name, fitness regime and overrides."""
        return TaskDefinition(self.task, self.fitness, dict(self.reward), dict(self.rover))

    def task_record(self) -> dict:
        """Every number that defines the run's task (``task_definition.describe``)."""
        return task_definition.describe(self.task_definition(),
                                        reset_noise_scale=self.reset_noise_scale,
                                        steps=self.steps)

    def to_dict(self) -> dict:
        """Every field, but ``physics`` and ``device`` only for a run off MuJoCo C: a
        MuJoCo C run's config.yaml, checkpoint and study records read as they did before
        the fields existed (a missing one is its default)."""
        d = asdict(self)
        if self.physics == PHYSICS[0]:
            d.pop('physics')
            d.pop('device')
        return d

    def identity(self) -> dict:
        """What must match for ``--resume`` (threads do not change results; the device only
        within float32 rounding, so a Warp run may resume on another)."""
        d = {**self.to_dict(), 'physics': self.physics}
        d.pop('threads')
        d.pop('device', None)
        d.pop('generations')
        return d


def load_run_config(path: Path | str | None, **overrides) -> RunConfig:
    """A RunConfig from a YAML preset (or the defaults), then command-line overrides
    (None: not given). Raises ConfigError (one line naming the file and the key, or the
    flag: ``--steps: expected int >= 1, got int (0)``)."""
    config = RunConfig()
    if path is not None:
        config = from_mapping(RunConfig, read_yaml(path), where=str(path))
    given = {k: v for k, v in overrides.items() if v is not None}
    try:
        return from_mapping(RunConfig, given, base=config)
    except ConfigError as error:
        key, _, rest = str(error).partition(':')
        if key in given:
            raise ConfigError(f'--{key.replace("_", "-")}:{rest}') from None
        raise ConfigError(f'command line: {error}') from None
