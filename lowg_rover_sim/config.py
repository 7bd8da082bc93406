"""Typed configuration of the rover simulation, validated once at load.

``config/rover.yaml`` (ROS 2 parameter-file format, node ``lowg_sim``) holds the physics
settings; ``config/worlds.yaml`` the gravities of the worlds and the fitness weights
(thesis 4.5). Every value has a typed default here; a file may override any subset.
An unknown key or a value of the wrong type is refused with one line naming it.
"""
from dataclasses import dataclass, fields, replace
import math
from pathlib import Path
from typing import Any

import yaml

from lowg_rover_sim.resources import resource_path

EARTH_GRAVITY_MPS2 = 9.81


class ConfigError(ValueError):
    """A configuration file or value that does not fit; the message is one line."""


@dataclass(frozen=True)
class SimConfig:
    """Physics and episode settings of the rover (``config/rover.yaml``)."""

    timestep_s: float = 0.01
    frame_skip: int = 2
    episode_steps: int = 1000
    reset_noise_scale: float = 0.05
    spawn_height_m: float = 0.85
    friction: float = 1.0
    leg_effort_nm: float = 60.0
    wheel_effort_nm: float = 10.0
    leg_stiffness_nm_per_rad: float = 150.0
    leg_damping_nms_per_rad: float = 5.0

    @property
    def control_dt_s(self) -> float:
        """Seconds per control step: a whole multiple (frame_skip) of the physics step."""
        return self.timestep_s * self.frame_skip

    def validate(self) -> 'SimConfig':
        _positive(self, 'timestep_s', 'frame_skip', 'episode_steps', 'spawn_height_m',
                  'friction', 'leg_effort_nm', 'wheel_effort_nm')
        if not (0.0 <= self.reset_noise_scale < 1.0):
            raise ConfigError(f'reset_noise_scale must be in [0, 1), got {self.reset_noise_scale}')
        for name in ('leg_stiffness_nm_per_rad', 'leg_damping_nms_per_rad'):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0:
                raise ConfigError(f'{name} must be a finite number >= 0, got {value}')
        return self


@dataclass(frozen=True)
class RewardConfig:
    """Weights of the named fitness terms (thesis 4.5), given for Earth gravity."""

    forward_weight: float = 1.0
    energy_weight_earth: float = 0.5
    impact_weight_earth: float = 0.0005
    impact_threshold_n_earth: float = 400.0
    survival_reward: float = 1.0

    def validate(self) -> 'RewardConfig':
        for f in fields(self):
            value = getattr(self, f.name)
            if not math.isfinite(value) or value < 0:
                raise ConfigError(f'reward.{f.name} must be a finite number >= 0, got {value}')
        return self


@dataclass(frozen=True)
class WorldConfig:
    """One world: its gravity and the reward weights scaled to it."""

    name: str
    gravity_mps2: float
    reward: RewardConfig
    energy_weight_scale: float = 1.0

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


def _positive(obj: Any, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ConfigError(f'{name} must be a finite number > 0, got {value!r}')


def _typed(cls, values: dict, where: str):
    """Build dataclass ``cls`` from ``values``, checking keys and types against its defaults."""
    if not isinstance(values, dict):
        raise ConfigError(f'{where}: expected a mapping, got {type(values).__name__}')
    known = {f.name: f for f in fields(cls)}
    out = {}
    for key, value in values.items():
        if key not in known:
            raise ConfigError(f'{where}: unknown key {key!r}; expected one of {sorted(known)}')
        default = getattr(cls, key, None)
        if isinstance(default, bool) or isinstance(value, bool):
            ok = isinstance(value, type(default))
        elif isinstance(default, int) and not isinstance(default, bool):
            ok = isinstance(value, int)
        elif isinstance(default, float):
            ok = isinstance(value, (int, float))
            value = float(value) if ok else value
        else:
            ok = True
        if not ok:
            raise ConfigError(f'{where}: {key} must be {type(default).__name__}, got {value!r}')
        out[key] = value
    return out


def read_yaml(path: Path | str) -> Any:
    """``yaml.safe_load`` a file, refusing a missing or malformed one with one line."""
    path = Path(path)
    try:
        with open(path, encoding='utf-8') as stream:
            return yaml.safe_load(stream)
    except FileNotFoundError:
        raise ConfigError(f'config file {path} does not exist') from None
    except yaml.YAMLError as error:
        first_line = str(error).splitlines()[0]
        raise ConfigError(f'config file {path} is not valid YAML: {first_line}') from None


def load_sim_config(path: Path | str | None = None, **overrides) -> SimConfig:
    """Load ``config/rover.yaml`` (or ``path``) into a validated SimConfig."""
    data = read_yaml(path or resource_path('config', 'rover.yaml')) or {}
    if not isinstance(data, dict):
        raise ConfigError('rover.yaml: expected lowg_sim: ros__parameters: {...}')
    params = data.get('lowg_sim', {}).get('ros__parameters', {})
    values = _typed(SimConfig, params, 'rover.yaml lowg_sim.ros__parameters')
    values.update(_typed(SimConfig, overrides, 'sim config override'))
    return SimConfig(**values).validate()


def load_worlds(path: Path | str | None = None) -> dict[str, WorldConfig]:
    """Load ``config/worlds.yaml``: world and variant name -> WorldConfig."""
    data = read_yaml(path or resource_path('config', 'worlds.yaml'))
    if not isinstance(data, dict) or 'worlds' not in data:
        raise ConfigError('worlds.yaml: expected a mapping with a "worlds" section')
    reward = RewardConfig(**_typed(RewardConfig, data.get('reward', {}), 'worlds.yaml reward'))
    reward.validate()
    worlds = {}
    for name, spec in data['worlds'].items():
        if not isinstance(spec, dict) or 'gravity_mps2' not in spec:
            raise ConfigError(f'worlds.yaml: world {name!r} needs gravity_mps2')
        gravity = spec['gravity_mps2']
        if not isinstance(gravity, (int, float)) or not (0 <= gravity < 100):
            raise ConfigError(f'worlds.yaml: {name}.gravity_mps2 must be in [0, 100), '
                              f'got {gravity!r}')
        worlds[name] = WorldConfig(name=name, gravity_mps2=float(gravity), reward=reward)
    for name, spec in (data.get('variants') or {}).items():
        base = spec.get('world') if isinstance(spec, dict) else None
        if base not in worlds:
            raise ConfigError(f'worlds.yaml: variant {name!r} names unknown world {base!r}')
        scale = spec.get('energy_weight_scale', 1.0)
        worlds[name] = replace(worlds[base], name=name, energy_weight_scale=float(scale))
    return worlds
