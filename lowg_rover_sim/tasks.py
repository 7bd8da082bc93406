"""The task registry: every task name, and what builds it (:func:`make_task`).

Two sources, each name written once:

- the rover's worlds and their variants (thesis 4.5): the entries of
  ``config/worlds.yaml`` (or of the file ``$LOWG_WORLDS`` names,
  :func:`lowg_rover_sim.config.worlds_path`), each a
  :class:`~lowg_rover_sim.rover_task.RoverTask`; a new world is one entry there;
- the other tasks, one table (:data:`TASK_CLASSES`): name -> ``'module:Class'``, a
  :class:`~lowg_rover_sim.task_base.Task` subclass built with no argument, imported on
  first use (Gymnasium's v5 benchmarks, thesis 4.4: :mod:`lowg_rover_sim.benchmark_tasks`).
  A new task is one module plus one entry there.

The base class lives in :mod:`lowg_rover_sim.task_base`, which imports no task: nothing
that a task or the physics imports comes back here. ``TASKS``, ``ROVER_TASKS`` and
``VARIANT_TASKS`` are read from the worlds file at each use (:func:`task_names`).
"""
import importlib

from lowg_rover_sim import config
from lowg_rover_sim.base.cli import UserError
from lowg_rover_sim.config import load_sim_config, load_worlds, SimConfig
from lowg_rover_sim.rover_task import RoverTask
from lowg_rover_sim.spec import rover_task_names
from lowg_rover_sim.task_base import finite_rows, StepBuffers, StepOutputs, Task
from lowg_rover_sim.task_definition import check, resolve, TaskDefinition

TASK_CLASSES = {
    'swimmer': 'lowg_rover_sim.benchmark_tasks:SwimmerTask',
    'halfcheetah': 'lowg_rover_sim.benchmark_tasks:HalfCheetahTask',
    'ant': 'lowg_rover_sim.benchmark_tasks:AntTask',
}
"""Task name -> ``'module:Class'`` of the tasks that are not worlds of the rover."""

BENCHMARK_TASKS = tuple(TASK_CLASSES)
"""Gymnasium's v5 benchmarks (thesis 4.4), with Gymnasium's rewards and terminations."""

__all__ = ['BENCHMARK_TASKS', 'finite_rows', 'make_task', 'RoverTask', 'StepBuffers',
           'StepOutputs', 'Task', 'TASK_CLASSES', 'task_names', 'unknown_task',
           'UnknownTaskError']


class UnknownTaskError(UserError):
    """An unknown task name; the message lists the valid ones."""


def task_names(worlds_path=None) -> tuple[str, ...]:
    """Every task: the rover's worlds, the benchmarks, then the worlds' variants."""
    return config.world_names(worlds_path) + BENCHMARK_TASKS \
        + config.variant_names(worlds_path)


def unknown_task(name, worlds_path=None) -> UnknownTaskError:
    """The one-line refusal of ``name`` (raise it), listing the known tasks."""
    return UnknownTaskError(
        f'unknown task {name!r}; valid tasks: {", ".join(task_names(worlds_path))}')


def task_class(name: str) -> type[Task]:
    """The class of the table's task ``name`` (imported now)."""
    module, _, cls = TASK_CLASSES[name].partition(':')
    return getattr(importlib.import_module(module), cls)


def make_task(name, *, sim_config: SimConfig | None = None,
              worlds_path: str | None = None) -> Task:
    """Build the task ``name``: a name of :func:`task_names`, or a
    :class:`~lowg_rover_sim.task_definition.TaskDefinition` (a task under a fitness regime,
    with overrides; ConfigError, one line, for a bad one). An unknown name raises
    :class:`UnknownTaskError` (one line listing the known ones)."""
    if isinstance(name, TaskDefinition):
        definition, name = name, name.task
        if name not in task_names(worlds_path):
            raise unknown_task(name, worlds_path)
        check(definition, rover_task=name not in TASK_CLASSES, worlds_path=worlds_path)
        if not definition.is_default:
            world, sim = resolve(definition, sim_config=sim_config, worlds_path=worlds_path)
            return RoverTask(world, sim)
    if name in TASK_CLASSES:
        task = task_class(name)()
        task.name = name
        return task
    if name in rover_task_names(worlds_path):
        worlds = load_worlds(worlds_path)
        return RoverTask(worlds[name], sim_config or load_sim_config())
    raise unknown_task(name, worlds_path)


_NAMES = {'TASKS': task_names, 'ROVER_TASKS': config.world_names,
          'VARIANT_TASKS': config.variant_names}


def __getattr__(name: str):
    """``TASKS`` (every task, :func:`task_names`), ``ROVER_TASKS`` (the worlds) and
    ``VARIANT_TASKS`` (their variants), read from the worlds file at each use."""
    if name in _NAMES:
        return _NAMES[name]()
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
