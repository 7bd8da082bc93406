"""What defines a task beyond its name: the fitness regime and the run's own overrides.

A run is defined by everything that decides its bits (BRIEF decision 9). For the rover
that is the world (gravity, thesis 4.5), the reward weights and survival reward, and the
rover's physics (the legs' passive stiffness and damping, friction, episode length).
:class:`TaskDefinition` names them compactly (the task, a fitness regime of
``config/worlds.yaml`` and overrides); :func:`resolve` turns it into the world and physics
settings a :class:`~lowg_rover_sim.rover_task.RoverTask` is built from, and :func:`describe`
into the full record (every number) that a run directory and a genome file keep.

The layers, lowest first: ``RewardConfig``/``SimConfig`` defaults, ``worlds.yaml``'s
``reward`` and ``rover.yaml``, the regime's ``reward``/``rover``, the regime's overrides
for the task's world (``worlds``; a variant takes its world's), the definition's
``reward``/``rover``. The Gymnasium benchmarks keep Gymnasium's rewards: only the
``default`` regime and no overrides apply to them.

No mujoco here: a controller or a report can read a definition without a simulator.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from typing import Any, Mapping

from lowg_rover_sim.base.typed_config import ConfigError, from_mapping, invalid
from lowg_rover_sim.config import (
    check_overrides,
    DEFAULT_FITNESS,
    load_fitness_regimes,
    load_sim_config,
    load_worlds,
    RewardConfig,
    SimConfig,
    world_of,
    WorldConfig,
)
from lowg_rover_sim.spec import rover_task_names

__all__ = ['describe', 'resolve', 'TaskDefinition']


@dataclass(frozen=True)
class TaskDefinition:
    """A task by name, under a fitness regime, with overrides.

    ``task``: a task name (``TASKS``); ``fitness``: a regime of ``worlds.yaml``'s
    ``fitness`` section; ``reward``: overrides of :class:`RewardConfig` fields;
    ``rover``: overrides of :class:`SimConfig` fields (applied over the regime's).
    """

    task: str
    fitness: str = DEFAULT_FITNESS
    reward: Mapping[str, Any] = field(default_factory=dict)
    rover: Mapping[str, Any] = field(default_factory=dict)

    @property
    def is_default(self) -> bool:
        """No regime and no overrides: the task as its name alone builds it."""
        return self.fitness == DEFAULT_FITNESS and not self.reward and not self.rover

    def __str__(self) -> str:
        if self.is_default:
            return self.task
        parts = [f'fitness {self.fitness}'] if self.fitness != DEFAULT_FITNESS else []
        parts += [f'{k}={v}' for k, v in {**self.reward, **self.rover}.items()]
        return f'{self.task} ({", ".join(parts)})'

    def to_dict(self) -> dict:
        return {'task': self.task, 'fitness': self.fitness, 'reward': dict(self.reward),
                'rover': dict(self.rover)}


def as_definition(task: str | TaskDefinition) -> TaskDefinition:
    return task if isinstance(task, TaskDefinition) else TaskDefinition(str(task))


def check(definition: TaskDefinition, *, rover_task: bool, worlds_path=None) -> None:
    """Refuse, with one line (ConfigError), a regime that does not exist, an override of
    an unknown field or out of range, or any of them on a task that is not the rover's."""
    regimes = load_fitness_regimes(worlds_path)
    if definition.fitness not in regimes:
        raise invalid('fitness', 'one of ' + ', '.join(regimes), definition.fitness)
    if not rover_task and not definition.is_default:
        raise ConfigError(f'fitness/reward/rover: task {definition.task!r} keeps '
                          "Gymnasium's reward; only the rover's tasks take a fitness regime "
                          'or overrides')
    check_overrides(definition.reward, definition.rover)


def resolve(definition: TaskDefinition, *, sim_config: SimConfig | None = None,
            worlds_path=None) -> tuple[WorldConfig, SimConfig]:
    """The world (its reward weights resolved) and the physics settings of a rover task.

    ``sim_config``: the base physics settings (default ``config/rover.yaml``)."""
    check(definition, rover_task=True, worlds_path=worlds_path)
    world = load_worlds(worlds_path)[definition.task]
    regime = load_fitness_regimes(worlds_path)[definition.fitness]
    own = regime.world_overrides(world_of(definition.task, worlds_path))
    reward, sim = world.reward, sim_config or load_sim_config()
    for layer in (regime, own, definition):
        reward = from_mapping(RewardConfig, dict(layer.reward), base=reward, key='reward')
        sim = from_mapping(SimConfig, dict(layer.rover), base=sim, key='rover')
    return replace(world, reward=reward), sim


def describe(definition: TaskDefinition, *, reset_noise_scale: float | None = None,
             steps: int | None = None) -> dict:
    """Every number that defines the task, JSON-able: what a run directory's
    ``final.json`` and a genome file record. ``reset_noise_scale``/``steps``: the run's
    (None: the task's own)."""
    record = definition.to_dict()
    if definition.task not in rover_task_names():  # a benchmark: Gymnasium's reward
        record.update(reset_noise_scale=reset_noise_scale, episode_steps=steps)
        return record
    world, sim = resolve(definition)
    record.update(
        gravity_mps2=world.gravity_mps2, energy_weight_scale=world.energy_weight_scale,
        resolved_reward=asdict(world.reward), resolved_rover=asdict(sim),
        reset_noise_scale=sim.reset_noise_scale if reset_noise_scale is None
        else float(reset_noise_scale),
        episode_steps=sim.episode_steps if steps is None else min(int(steps),
                                                                  sim.episode_steps))
    return record
