"""Controller settings (lowg_snn_controller.config): dataclass defaults, controllers.yaml
overrides, and the descriptions that genome files store."""
from dataclasses import replace
import json

import numpy as np
import pytest

from lowg_snn_controller.config import (
    ConfigError,
    ControllerConfig,
    load_config,
    to_dict,
    validate,
)
from lowg_snn_controller.genome_file import load_genome
from lowg_snn_controller.policy import make_policy, policy_from_description

# Descriptions as genome files of the code before the dataclasses stored them
# (policy.description(), obs_dim 5, act_dim 3): they must still load.
OLD_CONFIG_COMMON = {'bias_init_std': 0.1, 'dtype': 'float32', 'obs_clip': 1000.0,
                     'weight_init_scale': 1.0}
OLD_SNN = {'context_factor': 2, 'gain_bounds': [-12.566370614359172, 12.566370614359172],
           'gain_init': [-3.141592653589793, 3.141592653589793], 'neuron_model': 'berland',
           'spike_train_length': 10}
OLD_DESCRIPTIONS = {
    'snn-berland': (416, {'common': OLD_CONFIG_COMMON, 'snn': OLD_SNN, 'neurons': {'berland': {
        'bounds': {'a': [0.0, 1.0], 'b': [0.0, 1.0], 'c': [0.05, 4.0]},
        'init': {'a': [0.5, 1.0], 'b': [0.0, 0.5], 'c': [0.2, 2.0]},
        'initial_threshold': 1.0}}}),
    'snn-izhikevich': (506, {'common': OLD_CONFIG_COMMON,
                             'snn': {**OLD_SNN, 'neuron_model': 'izhikevich'},
                             'neurons': {'izhikevich': {
                                 'bounds': {'a': [0.001, 0.2], 'b': [0.0, 0.5],
                                            'c': [-80.0, -40.0], 'd': [0.0, 10.0],
                                            'k1': [0.0, 0.1], 'k2': [0.0, 10.0],
                                            'k3': [50.0, 200.0], 'threshold': [10.0, 50.0]},
                                 'dt': 1.0,
                                 'init': {'a': [0.01, 0.05], 'b': [0.2, 0.25],
                                          'c': [-70.0, -50.0], 'd': [2.0, 8.0],
                                          'k1': [0.0395, 0.04], 'k2': [5.0, 5.05],
                                          'k3': [139.0, 140.0], 'threshold': [28.0, 32.0]},
                                 'substeps': 2, 'u_init': -13.0, 'v_init': -65.0,
                                 'v_limit': 1000.0}}}),
    'snn-lif': (398, {'common': OLD_CONFIG_COMMON, 'snn': {**OLD_SNN, 'neuron_model': 'lif'},
                      'neurons': {'lif': {
                          'bounds': {'leak': [0.0, 1.0], 'threshold': [0.05, 4.0]},
                          'init': {'leak': [0.5, 1.0], 'threshold': [0.2, 2.0]}}}}),
    'rnn': (347, {'common': OLD_CONFIG_COMMON, 'rnn': {'recurrent_factor': 2}}),
    'mlp': (1323, {'common': OLD_CONFIG_COMMON,
                   'mlp': {'hidden_factor': 1, 'hidden_layers': 3, 'history': 4}}),
}


def _old_description(name):
    size, config = OLD_DESCRIPTIONS[name]
    return {'act_dim': 3, 'arch': name.split('-')[0], 'config': config,
            'format': 'lowg_snn_controller.policy', 'genome_size': size, 'obs_dim': 5,
            'version': 1}


def _write_old_genome_file(path, description, genome):
    np.savez(path, genome=genome, description=np.array(json.dumps(description,
                                                                  sort_keys=True)),
             task=np.array('moon'), fitness=np.array(12.5),
             format_version=np.array(1, dtype=np.int64))


@pytest.mark.parametrize('name', sorted(OLD_DESCRIPTIONS))
def test_old_genome_files_load_and_rebuild_the_same_policy(tmp_path, name):
    description = _old_description(name)
    arch, _, model = name.partition('-')
    current = make_policy(arch, 5, 3, {'snn': {'neuron_model': model}} if model else None)
    genome = current.init_genomes(np.random.default_rng(3), 1)[0]
    path = tmp_path / f'{name}.npz'
    _write_old_genome_file(path, description, genome)
    record = load_genome(path)
    policy = record.policy()
    assert policy.genome_size == description['genome_size'] == current.genome_size
    assert policy.config == current.config
    assert policy.description() == current.description()
    obs = np.random.default_rng(4).normal(size=(1, 2, 5))
    params = policy.unpack(record.genome)
    actions, _ = policy.step(params, policy.initial_state(1, 2), obs)
    expected, _ = current.step(current.unpack(genome), current.initial_state(1, 2), obs)
    np.testing.assert_array_equal(actions, expected)


def test_a_description_from_before_common_dtype_rebuilds_a_float64_network():
    description = _old_description('snn-berland')
    description['config']['common'] = {k: v for k, v in OLD_CONFIG_COMMON.items()
                                       if k != 'dtype'}
    assert policy_from_description(description).config.common.dtype == 'float64'


def test_a_description_with_a_wrong_type_is_refused_in_one_line():
    description = _old_description('rnn')
    description['config']['rnn'] = {'recurrent_factor': True}
    with pytest.raises(ValueError, match=r'^rnn.recurrent_factor: expected int, got bool'):
        policy_from_description(description)


def test_the_config_the_networks_read_is_the_dataclass_defaults():
    defaults = ControllerConfig()
    assert validate(None) == defaults == load_config()
    assert defaults.snn.gain_bounds == (-4 * np.pi, 4 * np.pi)
    assert defaults.neurons.berland.bounds.c == (0.05, 4.0)
    policy = make_policy('snn', 5, 3)
    assert policy.config == defaults and policy.network.config is policy.config
    assert policy.network.neuron.settings is policy.config.neurons.berland


def test_plain_dicts_are_the_boundary_a_description_round_trips():
    """to_dict gives JSON data (pairs as lists); validate reads it back to the same config;
    a policy refuses a dict in place of the typed config."""
    config = validate({'snn': {'input_mapping': 'one_to_one', 'neuron_model': 'lif'}})
    data = to_dict(config)
    assert data['snn']['gain_bounds'] == [-4 * np.pi, 4 * np.pi]
    assert json.loads(json.dumps(data)) == data
    assert validate(data) == config
    policy = make_policy('snn', 5, 3, {'snn': {'neuron_model': 'lif'}})
    assert policy.description()['config'] == {
        'common': to_dict(policy.config.common), 'snn': to_dict(policy.config.snn),
        'neurons': {'lif': to_dict(policy.config.neurons.lif)}}
    from lowg_snn_controller.policy import Policy
    with pytest.raises(TypeError, match='expected a ControllerConfig'):
        Policy('snn', 5, 3, data)


def test_an_override_changes_only_the_keys_it_names(tmp_path):
    path = tmp_path / 'controllers.yaml'
    path.write_text('neurons:\n  berland:\n    init: {a: [0.6, 1]}\nsnn:\n'
                    '  spike_train_length: 20\n')
    config, defaults = load_config(path), ControllerConfig()
    assert config.neurons.berland.init == type(defaults.neurons.berland.init)(
        a=(0.6, 1.0), b=(0.0, 0.5), c=(0.2, 2.0))
    assert config.neurons.berland.bounds == defaults.neurons.berland.bounds
    assert config.snn == replace(defaults.snn, spike_train_length=20)
    assert (config.common, config.mlp, config.rnn) == \
        (defaults.common, defaults.mlp, defaults.rnn)
    assert config.neurons.lif == defaults.neurons.lif


@pytest.mark.parametrize('text, expected', [
    ('snn:\n  context_factor: 2\n  context_factor: 3\n',
     'line 3, column 3: duplicate key .context_factor.'),
    ('common:\n  dtype: float16\n', "common.dtype: expected one of 'float32', 'float64'"),
    ('common:\n  obs_clip: .inf\n', r'common.obs_clip: expected a finite number'),
    ('mlp:\n  hidden_layers: 0\n', r'mlp.hidden_layers: expected a positive int, got int \(0\)'),
    ('mlp:\n  hidden_layers: true\n', r'mlp.hidden_layers: expected int, got bool \(true\)'),
    ('neurons:\n  lif:\n    bounds: {leak: [1, 0]}\n',
     r'neurons.lif.bounds.leak: expected a \[low, high\] pair of finite numbers with '
     r'low <= high'),
    ('neurons:\n  lif:\n    tau: 3\n', "unknown key 'neurons.lif.tau'; valid keys: bounds, init"),
])
def test_a_bad_controllers_file_is_refused_naming_the_file_and_key(tmp_path, text, expected):
    path = tmp_path / 'controllers.yaml'
    path.write_text(text)
    with pytest.raises(ConfigError, match=f'^{path}(: |, ){expected}') as info:
        load_config(path)
    assert '\n' not in str(info.value)
