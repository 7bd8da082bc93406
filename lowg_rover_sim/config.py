"""Typed configuration of the rover simulation (thesis 1.1, 4.5), checked once at load.

The dataclasses below hold every default; ``config/rover.yaml`` (overrides of
:class:`SimConfig`, a plain mapping) and ``config/worlds.yaml`` (the worlds, their
variants and overrides of :class:`RewardConfig`) hold what differs. Both are read by
:mod:`lowg_rover_sim.base.typed_config`: an unknown key, a duplicate key or a value of the wrong
type or range is refused with one line naming the file and the key.

The worlds are the entries of ``worlds.yaml``'s ``worlds`` and ``variants`` sections, and
nothing else: :func:`world_names` and :func:`variant_names` read them, so a new world of
the rover is one line there. The file read is ``config/worlds.yaml``, or the file that the
environment variable ``LOWG_WORLDS`` (:data:`WORLDS_ENV`) names, or a ``path`` argument;
each file is read and checked once (again only when it changes).

``rover.yaml`` is not a ROS parameter file: the physics settings build the MuJoCo model
that the headless evaluator, the sim node and the controller's rover spec (effort limits)
share, so they are not parameters of one node. The sim node's own parameters are those it
declares (``ros2 param list /lowg_sim``).
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
import functools
import os
from pathlib import Path
from typing import Any, Mapping

from lowg_rover_sim.base.resources import resource_path
from lowg_rover_sim.base.typed_config import (
    check_at_least,
    check_in,
    check_positive,
    check_types,
    ConfigError,
    from_mapping,
    invalid,
    load_file,
    read_yaml,
)

EARTH_GRAVITY_MPS2 = 9.81

__all__ = ['check_overrides', 'ConfigError', 'DEFAULT_EPISODE_STEPS', 'DEFAULT_FITNESS',
           'EARTH_GRAVITY_MPS2', 'FitnessRegime', 'load_fitness_regimes', 'load_sim_config',
           'load_worlds', 'read_yaml', 'RegimeWorld', 'RewardConfig', 'SimConfig',
           'variant_names', 'VariantSpec', 'WORLDS_ENV', 'world_names', 'world_of',
           'WorldConfig', 'worlds_path', 'WorldSpec', 'WorldsFile']

WORLDS_ENV = 'LOWG_WORLDS'
"""The environment variable that names another worlds file than ``config/worlds.yaml``
(a world added for an experiment, the extension test's): every command, and every worker
process it starts, then reads the worlds from there."""

DEFAULT_EPISODE_STEPS = 1000
"""Control steps of an episode (thesis 4.5: 1000; Gymnasium's v5 benchmarks' too)."""

DEFAULT_FITNESS = 'default'
"""The fitness regime of a run that names none (``make evolve``'s, and every run made
before regimes existed)."""

PHYSICS = ('mujoco', 'warp')
"""The physics a batch steps on (``--physics``): MuJoCo C, the reference and the
default, or MuJoCo Warp (:mod:`lowg_rover_sim.warp_physics`)."""


@dataclass(frozen=True)
class SimConfig:
    """Physics and episode settings of the rover (overrides: ``config/rover.yaml``)."""

    timestep_s: float = 0.01
    """MuJoCo physics timestep (s)."""
    frame_skip: int = 2
    """Physics steps per control step (control dt = timestep_s * frame_skip)."""
    episode_steps: int = DEFAULT_EPISODE_STEPS
    """Control steps of an episode (thesis 4.5: 1000)."""
    reset_noise_scale: float = 0.05
    """Initial qpos/qvel noise, uniform in [-scale, scale], in [0, 1); 0: deterministic."""
    spawn_height_m: float = 0.85
    """Height of the body's centre at the start of an episode (m)."""
    friction: float = 1.0
    """Sliding friction of the ground contact."""
    leg_effort_nm: float = 60.0
    """Effort limit (N m) of each leg motor, reached at |action| = 1."""
    wheel_effort_nm: float = 10.0
    """Effort limit (N m) of the reaction-wheel motor, reached at |action| = 1."""
    leg_stiffness_nm_per_rad: float = 150.0
    """Passive compliance of the leg joints (series-elastic drives, N m/rad, >= 0): a zero
    command holds the rest pose, the torque pulls the joint toward springref 0."""
    leg_damping_nms_per_rad: float = 5.0
    """Passive damping of the leg joints (N m s/rad, >= 0); 0: undamped."""

    def __post_init__(self):
        check_types(self)
        check_positive(self, 'timestep_s', 'frame_skip', 'episode_steps', 'spawn_height_m',
                       'friction', 'leg_effort_nm', 'wheel_effort_nm')
        check_in(self, 'reset_noise_scale', 0.0, 1.0)
        check_at_least(self, 0.0, 'leg_stiffness_nm_per_rad', 'leg_damping_nms_per_rad')

    @property
    def control_dt_s(self) -> float:
        """Seconds per control step: a whole multiple (frame_skip) of the physics step."""
        return self.timestep_s * self.frame_skip


@dataclass(frozen=True)
class RewardConfig:
    """Weights of the named fitness terms (thesis 4.5), given for Earth gravity: the energy
    and impact terms scale with gravity / 9.81 ("in lower gravity bodies, the cost of
    impact and energy used are decreased")."""

    forward_weight: float = 1.0
    """Reward per m/s of the body's forward (x) velocity."""
    energy_weight_earth: float = 0.5
    """Cost per sum(action^2) per step, at 9.81 m/s^2."""
    impact_weight_earth: float = 0.0005
    """Cost per newton of foot contact force above the impact threshold, at 9.81 m/s^2."""
    impact_threshold_n_earth: float = 400.0
    """Contact force (N) above which an impact costs, at 9.81 m/s^2 (scales with gravity)."""
    survival_reward: float = 1.0
    """Reward per control step survived."""
    fall_cost: float = 0.0
    """Cost of a fall: charged once, at the step the body or the wheel touches the ground
    (the episode's end), not scaled with gravity; 0: a fall only ends the episode."""

    def __post_init__(self):
        check_types(self)
        check_at_least(self, 0.0, 'forward_weight', 'energy_weight_earth',
                       'impact_weight_earth', 'impact_threshold_n_earth', 'survival_reward',
                       'fall_cost')


@dataclass(frozen=True)
class WorldSpec:
    """One world of ``worlds.yaml``'s ``worlds`` section."""

    gravity_mps2: float
    """Gravity (m/s^2), in [0, 100)."""

    def __post_init__(self):
        check_types(self)
        check_in(self, 'gravity_mps2', 0.0, 100.0)


@dataclass(frozen=True)
class VariantSpec:
    """A named variant of a world (``worlds.yaml``'s ``variants`` section)."""

    world: str
    """The world it varies (a key of ``worlds``)."""
    energy_weight_scale: float = 1.0
    """Factor on the world's energy weight (Appendix B: a lower movement cost on Ceres)."""

    def __post_init__(self):
        check_types(self)
        check_at_least(self, 0.0, 'energy_weight_scale')


def check_overrides(reward: Mapping[str, Any], rover: Mapping[str, Any]) -> None:
    """Refuse (ConfigError, one line naming the key) overrides of :class:`RewardConfig`
    (``reward``) or :class:`SimConfig` (``rover``) that name an unknown field or a value of
    the wrong type or range: a regime's, a regime's for one world, or a run's."""
    from_mapping(RewardConfig, dict(reward), key='reward')
    from_mapping(SimConfig, dict(rover), key='rover')


@dataclass(frozen=True)
class RegimeWorld:
    """A fitness regime's overrides for one world (thesis 4.5: "each environment is
    created with the same rover shape but different gravity and different fitness
    functions"), applied over the regime's own."""

    reward: dict[str, Any] = field(default_factory=dict)
    """Overrides of :class:`RewardConfig` (its field names) on this world."""
    rover: dict[str, Any] = field(default_factory=dict)
    """Overrides of :class:`SimConfig` (its field names) on this world."""

    def __post_init__(self):
        check_types(self)
        check_overrides(self.reward, self.rover)


@dataclass(frozen=True)
class FitnessRegime:
    """A named fitness regime (``worlds.yaml``'s ``fitness`` section): overrides of the
    reward weights and of the rover's physics (its passive legs, friction) that together
    define the landscape a run is evolved on. Applied over ``reward`` and ``rover.yaml``,
    then a world's own (``worlds``; a variant takes its world's); a run's own
    ``reward``/``rover`` overrides apply over the regime."""

    description: str = ''
    """What the regime is for and how it was calibrated (one paragraph)."""
    reward: dict[str, Any] = field(default_factory=dict)
    """Overrides of :class:`RewardConfig` (its field names), on every world."""
    rover: dict[str, Any] = field(default_factory=dict)
    """Overrides of :class:`SimConfig` (its field names), on every world."""
    worlds: dict[str, RegimeWorld] = field(default_factory=dict)
    """World name (a key of ``worlds``) -> overrides on that world alone."""

    def __post_init__(self):
        check_types(self)
        check_overrides(self.reward, self.rover)

    def world_overrides(self, world: str) -> RegimeWorld:
        """The overrides on ``world`` (a world's name, not a variant's); none if it has
        none."""
        return self.worlds.get(world, RegimeWorld())


@dataclass(frozen=True)
class WorldsFile:
    """``config/worlds.yaml``: the worlds (thesis 4.5), their variants, the reward weights
    and the fitness regimes."""

    worlds: dict[str, WorldSpec]
    """World name -> its gravity."""
    reward: RewardConfig = field(default_factory=RewardConfig)
    """Overrides of the fitness weights, shared by every world."""
    variants: dict[str, VariantSpec] = field(default_factory=dict)
    """Variant name -> the world it varies and how."""
    fitness: dict[str, FitnessRegime] = field(default_factory=dict)
    """Regime name -> its overrides; ``default`` (no overrides) is always there."""

    def __post_init__(self):
        check_types(self)
        default = self.fitness.get(DEFAULT_FITNESS)
        if default and (default.reward or default.rover or default.worlds):
            raise invalid(f'fitness.{DEFAULT_FITNESS}',
                          'no overrides (the default regime is the weights above)', 'overrides')
        for name, regime in self.fitness.items():
            for world in regime.worlds:
                if world not in self.worlds:
                    raise invalid(f'fitness.{name}.worlds.{world}',
                                  'a world of worlds: ' + ', '.join(self.worlds), world)
        for name, variant in self.variants.items():
            if variant.world not in self.worlds:
                raise invalid(f'variants.{name}.world',
                              'one of ' + ', '.join(self.worlds), variant.world)
            if name in self.worlds:
                raise invalid(f'variants.{name}', 'a name that is not also a world', name)


@dataclass(frozen=True)
class WorldConfig:
    """One world as a task uses it: its gravity and the reward weights scaled to it."""

    name: str
    """The world's (or variant's) name, the task name."""
    gravity_mps2: float
    """Gravity (m/s^2)."""
    reward: RewardConfig
    """The fitness weights, given for Earth."""
    energy_weight_scale: float = 1.0
    """Factor on the energy weight (a variant's)."""

    @property
    def gravity_ratio(self) -> float:
        """Gravity relative to Earth's; the energy and impact weights scale with it."""
        return self.gravity_mps2 / EARTH_GRAVITY_MPS2

    @property
    def energy_weight(self) -> float:
        return self.reward.energy_weight_earth * self.gravity_ratio * self.energy_weight_scale

    @property
    def impact_weight(self) -> float:
        return self.reward.impact_weight_earth * self.gravity_ratio

    @property
    def impact_threshold_n(self) -> float:
        return self.reward.impact_threshold_n_earth * self.gravity_ratio


def load_sim_config(path: Path | str | None = None, **overrides) -> SimConfig:
    """``config/rover.yaml`` (or ``path``) over the defaults, then ``overrides`` (keyword
    arguments, checked as the file's keys are). Raises ConfigError (one line)."""
    path = path or resource_path('config', 'rover.yaml')
    sim = load_file(SimConfig, path)
    return from_mapping(SimConfig, overrides, where='sim config override', base=sim)


def worlds_path(path: Path | str | None = None) -> Path:
    """The worlds file read: ``path``, else ``$LOWG_WORLDS``, else ``config/worlds.yaml``."""
    return Path(path or os.environ.get(WORLDS_ENV) or resource_path('config', 'worlds.yaml'))


def _worlds_file(path: Path | str | None = None) -> WorldsFile:
    path = worlds_path(path)
    try:
        stat = path.stat()
    except OSError:
        return load_file(WorldsFile, path)  # its one-line refusal
    return _load_worlds_file(str(path), stat.st_mtime_ns, stat.st_size)


@functools.lru_cache(maxsize=16)
def _load_worlds_file(path: str, _mtime_ns: int, _size: int) -> WorldsFile:
    return load_file(WorldsFile, path)


def world_names(path: Path | str | None = None) -> tuple[str, ...]:
    """The worlds of the rover (``worlds.yaml``'s ``worlds``, in the file's order)."""
    return tuple(_worlds_file(path).worlds)


def variant_names(path: Path | str | None = None) -> tuple[str, ...]:
    """The named variants of the worlds (``worlds.yaml``'s ``variants``, Appendix B)."""
    return tuple(_worlds_file(path).variants)


def load_fitness_regimes(path: Path | str | None = None) -> dict[str, FitnessRegime]:
    """The fitness regimes of ``config/worlds.yaml`` (or ``path``), ``default`` first."""
    regimes = _worlds_file(path).fitness
    return {DEFAULT_FITNESS: regimes.get(DEFAULT_FITNESS, FitnessRegime(
        description="The project's weights (RewardConfig and worlds.yaml's reward).")),
        **{k: v for k, v in regimes.items() if k != DEFAULT_FITNESS}}


def world_of(task: str, path: Path | str | None = None) -> str:
    """The world a task is on: its own name for a world, the varied world for a variant."""
    variant = _worlds_file(path).variants.get(task)
    return variant.world if variant else task


def load_worlds(path: Path | str | None = None) -> dict[str, WorldConfig]:
    """Load ``config/worlds.yaml`` (or ``path``): world and variant name -> WorldConfig."""
    spec = _worlds_file(path)
    worlds = {name: WorldConfig(name=name, gravity_mps2=world.gravity_mps2,
                                reward=spec.reward)
              for name, world in spec.worlds.items()}
    for name, variant in spec.variants.items():
        worlds[name] = replace(worlds[variant.world], name=name,
                               energy_weight_scale=variant.energy_weight_scale)
    return worlds
