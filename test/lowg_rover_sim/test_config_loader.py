"""The typed configuration loader (lowg_rover_sim.base.typed_config) and the sim's config files.

Every config section is a frozen dataclass holding the defaults, a docstring per field;
the files in config/ hold overrides. A mistake in a file is one line naming the file, the
key (or the line) and what is expected.
"""
import ast
from dataclasses import dataclass, field, fields, is_dataclass
import inspect
from typing import Literal

import pytest
import yaml

from lowg_evolution import run_config
from lowg_evolution.optimizers import cmaes, de, ga, nes
from lowg_rover_sim import config as sim_config
from lowg_rover_sim.base.resources import resource_path
from lowg_rover_sim.base.typed_config import (
    check_types,
    ConfigError,
    from_mapping,
    load_file,
    read_yaml,
)
from lowg_snn_controller import config as controller_config
from lowg_snn_controller import neurons


@dataclass(frozen=True)
class Inner:
    low: float = 0.5
    """a number"""


@dataclass(frozen=True)
class Example:
    count: int = 3
    """an int"""
    flag: bool = False
    """a bool"""
    scale: float = 1.0
    """a float"""
    cap: int | None = None
    """an optional int"""
    kind: Literal['a', 'b'] = 'a'
    """a choice"""
    pair: tuple[float, float] = (0.0, 1.0)
    """a pair"""
    inner: Inner = field(default_factory=Inner)
    """a section"""
    extra: dict = field(default_factory=dict)
    """a free mapping"""

    def __post_init__(self):
        check_types(self)


def _error(cls, data, **kwargs) -> str:
    with pytest.raises(ConfigError) as info:
        from_mapping(cls, data, where='f.yaml', **kwargs)
    message = str(info.value)
    assert '\n' not in message
    return message


@pytest.mark.parametrize('data, expected', [
    ({'count': True}, 'f.yaml: count: expected int, got bool (true)'),
    ({'count': 2.0}, 'f.yaml: count: expected int, got float (2.0)'),
    ({'count': '3'}, "f.yaml: count: expected int, got str ('3')"),
    ({'flag': 'false'}, "f.yaml: flag: expected bool (true or false), got str ('false')"),
    ({'flag': 0}, 'f.yaml: flag: expected bool (true or false), got int (0)'),
    ({'scale': True}, 'f.yaml: scale: expected float, got bool (true)'),
    ({'scale': None}, 'f.yaml: scale: expected float, got null'),
    ({'count': None}, 'f.yaml: count: expected int, got null'),
    ({'cap': False}, 'f.yaml: cap: expected int or null, got bool (false)'),
    ({'kind': 'c'}, "f.yaml: kind: expected one of 'a', 'b', got str ('c')"),
    ({'pair': [1.0]}, 'f.yaml: pair: expected a [low, high] pair of numbers'),
    ({'pair': [1.0, 'x']}, 'f.yaml: pair: expected a [low, high] pair of numbers'),
    ({'inner': {'low': 'x'}}, "f.yaml: inner.low: expected float, got str ('x')"),
    ({'inner': 3}, 'f.yaml: inner: expected a mapping of Inner settings, got int (3)'),
    ({'extra': [1]}, 'f.yaml: extra: expected a mapping'),
])
def test_a_value_of_the_wrong_type_is_refused_naming_the_key(data, expected):
    assert _error(Example, data).startswith(expected)


def test_an_unknown_key_lists_the_valid_ones():
    assert _error(Example, {'inner': {'hi': 1}}) == \
        "f.yaml: unknown key 'inner.hi'; valid keys: low"
    assert _error(Example, {'cuont': 1}).startswith(
        "f.yaml: unknown key 'cuont'; valid keys: count, flag, scale, cap, kind, pair,")


def test_values_are_converted_where_the_type_allows_and_the_rest_keeps_its_default():
    built = from_mapping(Example, {'scale': 2, 'cap': None, 'pair': [0, 3],
                                   'inner': {'low': 1}, 'extra': None})
    assert built == Example(scale=2.0, pair=(0.0, 3.0), inner=Inner(low=1.0))
    assert type(built.scale) is float and type(built.inner.low) is float
    assert built.extra == {}  # a section with nothing under it is empty
    base = Example(count=7, inner=Inner(low=0.25))
    merged = from_mapping(Example, {'flag': True}, base=base)
    assert (merged.count, merged.flag, merged.inner.low) == (7, True, 0.25)


def test_a_config_built_in_code_is_held_to_the_same_types():
    with pytest.raises(ConfigError, match=r'^count: expected int, got bool \(true\)$'):
        Example(count=True)
    assert Example(scale=1).scale.__class__ is float


def test_a_duplicate_key_is_refused_with_file_line_and_key(tmp_path):
    path = tmp_path / 'dup.yaml'
    path.write_text('a: 1\nsection:\n  x: 1\n  y: 2\n  x: 3\n')
    with pytest.raises(ConfigError) as info:
        read_yaml(path)
    assert str(info.value) == (f'{path}, line 5, column 3: duplicate key {"x"!r} (first '
                               'given on line 3); each key may appear once')
    path.write_text('a: 1\nb: 2\na: 1\n')  # even with the same value
    with pytest.raises(ConfigError, match=r'line 3, .*duplicate key .a.'):
        read_yaml(path)
    # plain PyYAML keeps the last value silently: this is what the loader guards against
    assert yaml.safe_load('a: 1\na: 2\n') == {'a': 2}


def test_a_yaml_syntax_error_names_the_file_and_line(tmp_path):
    path = tmp_path / 'bad.yaml'
    path.write_text('a: 1\nb: [1, 2\nc: 3\n')
    with pytest.raises(ConfigError) as info:
        read_yaml(path)
    message = str(info.value)
    assert message.startswith(f'{path}, line 3, column 2: not valid YAML: ')
    assert '\n' not in message


def test_missing_directory_and_binary_files_are_one_line_errors(tmp_path):
    for path, expected in ((tmp_path / 'none.yaml', 'does not exist'),
                           (tmp_path, 'is a directory')):
        with pytest.raises(ConfigError, match=expected):
            read_yaml(path)
    binary = tmp_path / 'binary.yaml'
    binary.write_bytes(b'\xff\xfe\x00\x81')
    with pytest.raises(ConfigError, match='not UTF-8'):
        read_yaml(binary)


def test_rover_yaml_is_a_plain_sim_config_override_not_a_ros_parameter_file(tmp_path):
    data = read_yaml(resource_path('config', 'rover.yaml')) or {}
    assert 'ros__parameters' not in str(data)
    assert set(data) <= {f.name for f in fields(sim_config.SimConfig)}
    path = tmp_path / 'rover.yaml'
    path.write_text('friction: 0.8\nframe_skip: 4\n')
    sim = sim_config.load_sim_config(path)
    assert (sim.friction, sim.frame_skip, sim.timestep_s) == (0.8, 4, 0.01)
    path.write_text('lowg_sim:\n  ros__parameters: {friction: 0.8}\n')
    with pytest.raises(ConfigError, match=f"^{path}: unknown key 'lowg_sim'; valid keys: "
                                          'timestep_s, frame_skip'):
        sim_config.load_sim_config(path)
    path.write_text('episode_steps: true\n')
    with pytest.raises(ConfigError, match=f'^{path}: episode_steps: expected int, got bool'):
        sim_config.load_sim_config(path)


def test_worlds_file_values_are_checked(tmp_path):
    path = tmp_path / 'worlds.yaml'
    for text, expected in (
            ('worlds: {moon: {gravity_mps2: -1}}', 'worlds.moon.gravity_mps2: expected a '
                                                   'number in [0, 100)'),
            ('worlds: {moon: {}}', 'worlds.moon.gravity_mps2: missing; expected float'),
            ('worlds: {moon: {gravity_mps2: "1.62"}}', 'worlds.moon.gravity_mps2: expected '
                                                       'float'),
            ('worlds: {moon: {gravity_mps2: 1.62}}\nvariants: {v: {world: mars}}',
             "variants.v.world: expected one of moon, got str ('mars')"),
            ('worlds: {moon: {gravity_mps2: 1.62}}\nreward: {survival_reward: -1}',
             'reward.survival_reward: expected a finite number >= 0'),
            ('worlds: {moon: {gravity_mps2: 1.62}}\n'
             'fitness: {hard: {worlds: {mars: {rover: {friction: 0.5}}}}}',
             "fitness.hard.worlds.mars: expected a world of worlds: moon, got str ('mars')"),
            ('worlds: {moon: {gravity_mps2: 1.62}}\n'
             'fitness: {hard: {worlds: {moon: {reward: {survival_reward: -1}}}}}',
             'fitness.hard.worlds.moon.reward.survival_reward: expected a finite number >= 0'),
            ('worlds: {moon: {gravity_mps2: 1.62}}\n'
             'fitness: {default: {worlds: {moon: {rover: {friction: 0.5}}}}}',
             'fitness.default: expected no overrides'),
            ('reward: {}', 'worlds: missing')):
        path.write_text(text + '\n')
        with pytest.raises(ConfigError, match=f'^{path}: ' + expected.replace('[', r'\[')
                           .replace('(', r'\(').replace(')', r'\)')):
            sim_config.load_worlds(path)


def _leaves(data, prefix=''):
    if isinstance(data, dict):
        for key, value in data.items():
            yield from _leaves(value, f'{prefix}.{key}' if prefix else key)
    else:
        yield prefix, data


def _value_at(obj, dotted):
    for name in dotted.split('.'):
        obj = obj[name] if isinstance(obj, dict) else getattr(obj, name)
    return list(obj) if isinstance(obj, tuple) else obj


@pytest.mark.parametrize('name, defaults', [
    ('rover.yaml', sim_config.SimConfig()),
    ('controllers.yaml', controller_config.ControllerConfig()),
    ('worlds.yaml', None),
])
def test_config_files_hold_overrides_not_copies_of_the_defaults(name, defaults):
    data = read_yaml(resource_path('config', name)) or {}
    if name == 'worlds.yaml':  # the worlds are data; the reward weights have defaults
        data, defaults = {'reward': data.get('reward') or {}}, sim_config.WorldsFile({})
    for key, value in _leaves(data):
        assert value != _value_at(defaults, key), f'{name}: {key} repeats its default'


def test_every_config_file_loads_with_its_loader():
    assert sim_config.load_sim_config() == sim_config.SimConfig()
    worlds = sim_config.load_worlds()
    assert set(worlds) == {'earth', 'mars', 'moon', 'ceres', 'ceres_low_movement_cost'}
    assert worlds['moon'].reward == sim_config.RewardConfig()
    assert controller_config.load_config() == controller_config.ControllerConfig()


@pytest.mark.parametrize('preset', ['evolve_quick.yaml', 'evolve_thesis.yaml'])
def test_a_run_preset_loads_every_value_it_states_and_the_defaults_for_the_rest(preset):
    """Each key of the preset reaches the RunConfig with its value (a loader that ignored
    the file, or a key, would fail here), and every field it leaves out keeps its default."""
    path = resource_path('config', preset)
    stated = read_yaml(path)
    loaded = run_config.load_run_config(path)
    defaults = run_config.RunConfig()
    assert stated, f'{preset} states no settings'
    for f in fields(run_config.RunConfig):
        expected = stated[f.name] if f.name in stated else getattr(defaults, f.name)
        assert getattr(loaded, f.name) == expected, (preset, f.name)
    assert set(stated) <= {f.name for f in fields(run_config.RunConfig)}


def test_the_presets_say_what_their_comments_say():
    """evolve_thesis.yaml states the defaults (the thesis protocol); evolve_quick.yaml is
    the short run of `make evolve` (30 generations of 40 on the Moon, DE with F 0.5)."""
    load = run_config.load_run_config
    assert load(resource_path('config', 'evolve_thesis.yaml')) == run_config.RunConfig()
    quick = load(resource_path('config', 'evolve_quick.yaml'))
    assert quick != run_config.RunConfig()
    assert (quick.task, quick.arch, quick.algo, quick.generations, quick.population,
            quick.early_stop, quick.hyper) == ('moon', 'snn', 'de', 30, 40, False, {'F': 0.5})


def _config_dataclasses():
    for module in (sim_config, controller_config, run_config, neurons, ga, nes, de, cmaes):
        for _, cls in inspect.getmembers(module, is_dataclass):
            if cls.__module__ == module.__name__ and cls is not controller_config.NeuronsConfig:
                yield cls


def test_the_neuron_sections_are_the_registered_models_settings():
    """NeuronsConfig is made from the neuron registry: a section per model, its type the
    model's settings dataclass (whose fields test_every_config_field_has_a_docstring
    checks), its default that dataclass' defaults."""
    from lowg_snn_controller.neuron_registry import neuron_model_classes

    models = neuron_model_classes()
    sections = {f.name: f.type for f in fields(controller_config.NeuronsConfig)}
    assert sections == {name: cls.settings for name, cls in models.items()}
    assert list(sections) == ['berland', 'izhikevich', 'lif']
    assert all(cls.settings.__doc__ for cls in models.values())


@pytest.mark.parametrize('cls', list(_config_dataclasses()), ids=lambda c: c.__name__)
def test_every_config_field_has_a_docstring(cls):
    """CleanRL's idiom: each field is followed by a string that says what it means."""
    body = ast.parse(inspect.getsource(cls)).body[0].body
    documented = {statement.target.id for statement, following in zip(body, body[1:])
                  if isinstance(statement, ast.AnnAssign)
                  and isinstance(following, ast.Expr)
                  and isinstance(following.value, ast.Constant)
                  and isinstance(following.value.value, str)}
    assert [f.name for f in fields(cls) if f.name not in documented] == []


def test_load_file_of_an_empty_file_gives_the_defaults(tmp_path):
    path = tmp_path / 'empty.yaml'
    path.write_text('# only comments\n')
    assert load_file(Example, path) == Example()
    path.write_text('- 1\n- 2\n')
    with pytest.raises(ConfigError, match=r'empty.yaml: expected a mapping of Example settings, '
                                          r'got a list \(\[1, 2\]\)'):
        load_file(Example, path)
