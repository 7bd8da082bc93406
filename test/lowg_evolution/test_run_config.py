"""Run presets (lowg_evolution.run_config): every value of a preset checked at load, so a
mistake is one line (exit code 2) from ``lowg-evolve --config F`` before any work, never
a run that silently does something else (issue 15, finding 5)."""
import os
from pathlib import Path
import subprocess
import sys

import pytest

from lowg_evolution.evolve_cli import main
from lowg_evolution.run_config import ConfigError, load_run_config, RunConfig
from lowg_evolution.run_files import write_config
from lowg_rover_sim.base.resources import resource_path

REPO = Path(__file__).resolve().parents[2]
# a run that would take seconds if a bad value slipped through (the old loader let these
# three run: early_stop "false" as true, 1-step episodes, one physics thread)
TINY = ('task: moon\nalgo: ga\ngenerations: 1\npopulation: 4\nepisodes: 1\n'
        'retest_episodes: 1\nfinal_episodes: 2\nsteps: 5\n')


def _evolve(tmp_path, capsys, text):
    path = tmp_path / 'preset.yaml'
    path.write_text(text)
    code = main(['--config', str(path), '--out', str(tmp_path / 'run'), '--no-progress'])
    captured = capsys.readouterr()
    return code, captured.err, path


@pytest.mark.parametrize('line, expected', [
    ('early_stop: "false"', "early_stop: expected bool (true or false), got str ('false')"),
    ('early_stop: 0', 'early_stop: expected bool (true or false), got int (0)'),
    ('steps: true', 'steps: expected int or null, got bool (true)'),
    ('threads: true', 'threads: expected int or null, got bool (true)'),
    ('population: 4.0', r'population: expected int, got float (4.0)'),
    ('population: null', 'population: expected int, got null'),
    ('seed: -1', 'seed: expected int >= 0, got int (-1)'),
    ('arch: cnn', "arch: expected one of 'snn', 'rnn', 'mlp', got str ('cnn')"),
    ('task: venus', 'task: expected one of '),
    ('reset_noise_scale: 20', 'reset_noise_scale: expected a number in [0, 10), got float'),
    ('controller: {snn: {spike_train_length: true}}',
     'controller.snn.spike_train_length: expected int, got bool (true)'),
    ('controller: {snn: {spike_train_lenght: 4}}',
     "unknown key 'controller.snn.spike_train_lenght'; valid keys: neuron_model,"),
    ('hyper: [0.5]', 'hyper: expected a mapping, got a list ([0.5])'),
])
def test_a_value_of_the_wrong_type_is_one_line_and_exit_code_2(tmp_path, capsys, line,
                                                               expected):
    # the bad line comes last: it overrides TINY's value of the same key
    key = line.split(':')[0]
    text = ''.join(row + '\n' for row in TINY.splitlines() if not row.startswith(key + ':'))
    code, err, path = _evolve(tmp_path, capsys, text + line + '\n')
    assert code == 2, err
    assert f': error: {path}: {expected}' in err, err
    assert err.count('\n') == 1 and 'Traceback' not in err
    assert not (tmp_path / 'run').exists()  # refused before any work


def test_a_duplicate_key_is_refused(tmp_path, capsys):
    code, err, path = _evolve(tmp_path, capsys, TINY + 'steps: 6\n')
    assert code == 2
    assert f'{path}, line 9, column 1: duplicate key {"steps"!r} (first given on line 8)' in err
    assert err.count('\n') == 1 and 'Traceback' not in err


def test_an_unknown_key_lists_the_valid_ones(tmp_path, capsys):
    code, err, path = _evolve(tmp_path, capsys, TINY + 'early_stopping: false\n')
    assert code == 2
    assert f"{path}: unknown key 'early_stopping'; valid keys: task, arch, algo, " \
        'generations, population, episodes, epoch, retest_episodes, final_episodes, ' \
        'early_stop, seed, threads, steps, reset_noise_scale, fitness, reward, rover, hyper, ' \
        'controller' in err


def test_a_yaml_syntax_error_names_the_file_and_line(tmp_path, capsys):
    code, err, path = _evolve(tmp_path, capsys, TINY + 'hyper: {F: 0.5\nseed: 1\n')
    assert code == 2
    assert f'{path}, line 10, column 5: not valid YAML: ' in err
    assert err.count('\n') == 1 and 'Traceback' not in err


def test_the_console_script_exits_2_without_a_traceback(tmp_path):
    path = tmp_path / 'preset.yaml'
    path.write_text(TINY + 'threads: true\n')
    env = {**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    result = subprocess.run(
        [sys.executable, '-m', 'lowg_evolution.evolve_cli', '--config', str(path), '--out',
         str(tmp_path / 'run')], cwd=REPO, env=env, capture_output=True, text=True,
        timeout=120)
    assert result.returncode == 2
    assert result.stderr.endswith(
        f'error: {path}: threads: expected int or null, got bool (true)\n')
    assert 'Traceback' not in result.stderr and result.stdout == ''


def test_flags_override_the_preset_and_are_checked_the_same_way(tmp_path):
    preset = resource_path('config', 'evolve_quick.yaml')
    config = load_run_config(preset, steps=50, seed=None)
    assert (config.steps, config.seed, config.generations) == (50, 0, 30)
    with pytest.raises(ConfigError, match=r'^--steps: expected int >= 1, got int \(0\)$'):
        load_run_config(preset, steps=0)  # named as the user typed it
    with pytest.raises(ConfigError, match=r'^--reset-noise-scale: expected '):
        load_run_config(preset, reset_noise_scale=-1.0)


def test_the_presets_are_the_protocols_they_name():
    quick = load_run_config(resource_path('config', 'evolve_quick.yaml'))
    assert (quick.task, quick.arch, quick.algo, quick.generations, quick.population,
            quick.episodes, quick.epoch, quick.retest_episodes, quick.final_episodes,
            quick.early_stop, quick.hyper) == ('moon', 'snn', 'de', 30, 40, 4, 10, 8, 100,
                                               False, {'F': 0.5})
    thesis = load_run_config(resource_path('config', 'evolve_thesis.yaml'))
    # thesis 4.4, 4.5: population 100, 15 episodes, re-test on 30 every 100 generations,
    # 500 generations, final test on 100
    assert (thesis.population, thesis.episodes, thesis.retest_episodes, thesis.epoch,
            thesis.generations, thesis.final_episodes) == (100, 15, 30, 100, 500, 100)
    assert thesis == RunConfig()  # the defaults are the thesis protocol


def test_a_runs_own_config_yaml_reads_back_as_the_same_config(tmp_path):
    """--resume continues with the run's config.yaml: what a run writes must load unchanged
    (null Optionals, empty mappings, floats written from ints)."""
    config = RunConfig(threads=2, reset_noise_scale=0, hyper={'F': 0.5},
                       controller={'snn': {'context_factor': 3}})
    write_config(tmp_path / 'config.yaml', config.to_dict())
    again = load_run_config(tmp_path / 'config.yaml')
    assert again == config and again.identity() == config.identity()
    assert again.reset_noise_scale == 0.0 and type(again.reset_noise_scale) is float


def test_a_config_built_in_code_is_checked_too():
    with pytest.raises(ConfigError, match=r'^steps: expected int or null, got bool \(true\)$'):
        RunConfig(steps=True)
    with pytest.raises(ConfigError, match=r'^population: expected int >= 2'):
        RunConfig(population=1)


def test_every_run_config_field_has_a_flag_with_its_doc_and_default(capsys):
    """lowg-evolve's flags are made from RunConfig's fields (run_flags): each one is listed
    by --help, with its docstring's first words and its default."""
    import dataclasses

    from lowg_rover_sim.base.typed_config import field_docs

    with pytest.raises(SystemExit):
        main(['--help'])
    text = ' '.join(capsys.readouterr().out.split())
    docs = field_docs(RunConfig)
    for f in dataclasses.fields(RunConfig):
        assert f'--{f.name.replace("_", "-")}' in text, f.name
        assert ' '.join(docs[f.name].split()[:4]) in text, f.name
    for flag in ('--retest-episodes', '--final-episodes', '--reset-noise-scale',
                 '--hyper', '--controller', '--no-early-stop'):
        assert flag in text
    assert '(default: 30)' in text and '(default: moon)' in text


def test_hyper_and_controller_flags_merge_over_the_preset(tmp_path):
    from lowg_evolution.evolve_cli import build_parser
    from lowg_evolution.run_flags import mapping_flags, with_overrides

    args = build_parser().parse_args(['--hyper', 'F=0.5', '--controller',
                                      'snn.neuron_model=lif'])
    config = with_overrides(RunConfig(hyper={'Cr': 0.8}), **mapping_flags(args))
    assert config.hyper == {'Cr': 0.8, 'F': 0.5}
    assert config.controller == {'snn': {'neuron_model': 'lif'}}
    assert config.hyper_config().F == 0.5
    with pytest.raises(ConfigError, match=r'^--hyper: hyper: de: F must be > 0'):
        with_overrides(config, hyper={'F': -1})
