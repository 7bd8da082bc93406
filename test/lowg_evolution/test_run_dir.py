"""lowg-evolve's run directory: what it refuses, what it repairs, one line for every
mistake (issue 15 findings 2, 4, 7), the early-stop flag and population_fitness.npz."""
import errno
import json
import os
from pathlib import Path

import numpy as np
import pytest

from lowg_evolution.evolve_cli import main
from lowg_snn_controller import load_genome

SMALL = ['--task', 'moon', '--arch', 'snn', '--population', '12', '--episodes', '2',
         '--epoch', '2', '--steps', '40', '--seed', '3', '--threads', '2', '--no-progress']


def evolve(out, *extra):
    return main(SMALL + ['--out', str(out), *extra])


def one_line_error(capsys) -> str:
    err = capsys.readouterr().err
    assert 'Traceback' not in err
    lines = [line for line in err.strip().splitlines() if line]
    assert len(lines) == 1, err
    return lines[0]


def npz_arrays(path: Path) -> dict:
    with np.load(path, allow_pickle=False) as archive:
        return {k: archive[k] for k in archive.files}


@pytest.fixture(scope='module')
def finished_run(tmp_path_factory):
    """A finished 3-generation DE run (with its files' bytes), copied by each test."""
    out = tmp_path_factory.mktemp('finished') / 'run'
    assert evolve(out, '--algo', 'de', '--generations', '3') == 0
    return {name: (out / name).read_bytes() for name in os.listdir(out)}


def copy_run(files: dict, out: Path) -> Path:
    out.mkdir(parents=True)
    for name, data in files.items():
        (out / name).write_bytes(data)
    return out


# -- finding 2: a directory that is not a run is left alone ------------------------------

def test_files_the_tool_did_not_write_are_not_touched_without_force(tmp_path, capsys):
    out = tmp_path / 'mine'
    out.mkdir()
    mine = {'best.npz': b'my genome', 'checkpoint.npz': b'my checkpoint',
            'final.json': b'{"my": "results"}'}
    for name, data in mine.items():
        (out / name).write_bytes(data)
    assert evolve(out, '--algo', 'de', '--generations', '1') == 2
    line = one_line_error(capsys)
    assert 'not written by a lowg-evolve run' in line and '--force' in line
    assert {p.name: p.read_bytes() for p in out.iterdir()} == mine
    assert evolve(out, '--algo', 'de', '--generations', '1', '--force') == 0
    assert load_genome(out / 'best.npz').task == 'moon'


def test_a_run_without_its_config_yaml_is_named_and_kept(tmp_path, capsys, finished_run):
    out = copy_run(finished_run, tmp_path / 'run')
    (out / 'config.yaml').unlink()
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert evolve(out, '--algo', 'de', '--generations', '3') == 2
    line = one_line_error(capsys)
    assert 'lowg-evolve run' in line and '--resume' in line and '--force' in line
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


# -- finding 4: --resume repairs a finished run from its checkpoint ------------------------

@pytest.mark.parametrize('damage', ['truncate', 'delete'])
def test_resume_rebuilds_best_history_and_population_fitness(tmp_path, capsys, finished_run,
                                                             damage):
    out = copy_run(finished_run, tmp_path / 'run')
    for name in ('best.npz', 'history.csv', 'population_fitness.npz'):
        if damage == 'delete':
            (out / name).unlink()
        else:
            (out / name).write_bytes(finished_run[name][:len(finished_run[name]) // 2])
    assert main(['--out', str(out), '--resume', '--no-progress']) == 0
    err = capsys.readouterr().err
    assert 'repaired from the checkpoint' in err
    assert all(n in err for n in ('best.npz', 'history.csv', 'population_fitness.npz'))
    assert (out / 'history.csv').read_bytes() == finished_run['history.csv']
    original = tmp_path / 'original'
    copy_run(finished_run, original)
    for name in ('best.npz', 'population_fitness.npz'):
        a, b = npz_arrays(out / name), npz_arrays(original / name)
        assert a.keys() == b.keys()
        assert all(a[k].tobytes() == b[k].tobytes() for k in a)
    assert json.loads((out / 'final.json').read_text()) == \
        json.loads(finished_run['final.json'])


def test_resume_without_config_yaml_takes_the_checkpoints_settings(tmp_path, capsys,
                                                                   finished_run):
    out = copy_run(finished_run, tmp_path / 'run')
    (out / 'config.yaml').unlink()
    assert main(['--out', str(out), '--resume', '--no-progress']) == 0
    assert (out / 'config.yaml').read_bytes() == finished_run['config.yaml']
    assert json.loads((out / 'final.json').read_text()) == \
        json.loads(finished_run['final.json'])


def test_a_resume_that_cannot_match_never_advises_force(tmp_path, capsys, finished_run):
    out = copy_run(finished_run, tmp_path / 'run')
    (out / 'config.yaml').unlink()
    assert main(['--out', str(out), '--resume', '--seed', '9', '--no-progress']) == 2
    line = one_line_error(capsys)
    assert 'differs in seed' in line and '--force' not in line
    (out / 'checkpoint.npz').unlink()
    assert main(['--out', str(out), '--resume', '--no-progress']) == 2
    line = one_line_error(capsys)
    assert 'checkpoint.npz is missing' in line and '--force' not in line
    assert (out / 'best.npz').read_bytes() == finished_run['best.npz']


# -- finding 7: one line, never a traceback ------------------------------------------------

def test_config_naming_a_directory(tmp_path, capsys):
    assert main(['--config', str(tmp_path), '--out', str(tmp_path / 'r')]) == 2
    assert 'is a directory' in one_line_error(capsys)


def test_a_yaml_error_names_the_file_and_the_line(tmp_path, capsys):
    config = tmp_path / 'broken.yaml'
    config.write_text('task: moon\nhyper: {F: 0.5\nseed: 1\n')
    assert main(['--config', str(config), '--out', str(tmp_path / 'r')]) == 2
    line = one_line_error(capsys)
    assert str(config) in line and 'line 3' in line
    assert not (tmp_path / 'r').exists()


def test_out_below_a_file(tmp_path, capsys):
    (tmp_path / 'file').write_text('x')
    assert evolve(tmp_path / 'file' / 'run', '--generations', '1') == 2
    line = one_line_error(capsys)
    assert 'lies below' in line and 'a file' in line
    assert (tmp_path / 'file').read_text() == 'x'


def test_a_config_yaml_that_is_not_a_mapping(tmp_path, capsys):
    out = tmp_path / 'run'
    out.mkdir()
    (out / 'config.yaml').write_text('- just\n- a list\n')
    assert evolve(out, '--generations', '1') == 2
    assert 'not a run configuration' in one_line_error(capsys)
    assert main(['--out', str(out), '--resume', '--no-progress']) == 2
    assert 'config.yaml' in one_line_error(capsys)


def test_a_checkpoint_missing_a_key(tmp_path, capsys, finished_run):
    out = copy_run(finished_run, tmp_path / 'run')
    arrays = npz_arrays(out / 'checkpoint.npz')
    del arrays['epoch_best']
    np.savez(out / 'checkpoint.npz', **arrays)
    assert main(['--out', str(out), '--resume', '--no-progress']) == 2
    line = one_line_error(capsys)
    assert 'checkpoint.npz is missing epoch_best' in line


def test_a_text_file_as_checkpoint_is_not_called_pickled(tmp_path, capsys, finished_run):
    out = copy_run(finished_run, tmp_path / 'run')
    (out / 'checkpoint.npz').write_text('generation: 3\n')
    assert main(['--out', str(out), '--resume', '--no-progress']) == 2
    line = one_line_error(capsys)
    assert 'not an npz (zip) archive' in line and 'pickle' not in line


def test_a_full_disk_is_one_line_and_leaves_the_files_whole(tmp_path, capsys, monkeypatch,
                                                            finished_run):
    out = copy_run(finished_run, tmp_path / 'run')
    real_fsync = os.fsync
    calls = []

    def fsync_on_a_full_disk(fd):  # fault injection: the disk fills after two writes
        calls.append(fd)
        if len(calls) > 2:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_fsync(fd)

    monkeypatch.setattr(os, 'fsync', fsync_on_a_full_disk)
    assert main(['--out', str(out), '--resume', '--generations', '5', '--no-progress']) == 1
    line = one_line_error(capsys)
    assert 'No space left on device' in line and 'cannot write' in line
    monkeypatch.setattr(os, 'fsync', real_fsync)
    assert not [p.name for p in out.iterdir() if p.name.endswith('.tmp')]
    for name in ('best.npz', 'checkpoint.npz', 'population_fitness.npz'):
        npz_arrays(out / name)  # each still whole (the old or the new version)
    assert main(['--out', str(out), '--resume', '--generations', '5', '--no-progress']) == 0


# -- issue 13: --early-stop / --no-early-stop, population_fitness.npz ---------------------

def test_early_stop_flags_override_the_config(tmp_path):
    config = tmp_path / 'c.yaml'
    config.write_text('early_stop: true\nepoch: 1\nalgo: de\nretest_episodes: 4\n')
    stopped = {}
    for flag in ('--early-stop', '--no-early-stop'):
        out = tmp_path / flag
        assert main(SMALL + ['--config', str(config), '--epoch', '1', '--generations', '6',
                             '--out', str(out), flag]) == 0
        rows = (out / 'history.csv').read_text().splitlines()[1:]
        stopped[flag] = len(rows)
        assert ('early_stop: true' if flag == '--early-stop' else 'early_stop: false') in \
            (out / 'config.yaml').read_text()
    assert stopped['--no-early-stop'] == 6
    assert stopped['--early-stop'] < 6  # some epoch of one generation does not improve


@pytest.mark.parametrize('algo', ['ga', 'de', 'nes', 'cmaes'])
def test_population_fitness_holds_every_individual_of_every_generation(tmp_path, algo):
    out = tmp_path / algo
    assert evolve(out, '--algo', algo, '--generations', '3') == 0
    saved = npz_arrays(out / 'population_fitness.npz')
    assert sorted(saved) == ['fitness', 'generation']
    assert saved['generation'].dtype == np.int64 and saved['fitness'].dtype == np.float64
    assert saved['generation'].tolist() == [0, 1, 2]
    assert saved['fitness'].shape == (3, 12)
    rows = (out / 'history.csv').read_text().splitlines()[1:]
    if algo in ('nes', 'cmaes'):  # the history's statistics are of the samples
        best = [float(r.split(',')[1]) for r in rows]
        assert np.nanmax(saved['fitness'], axis=1).tolist() == best
    else:  # generation 0: the initial population, all evaluated, is the population
        assert float(rows[0].split(',')[1]) == np.nanmax(saved['fitness'][0])


def test_population_fitness_is_nan_where_an_individual_failed(tmp_path):
    from dataclasses import replace

    from lowg_evolution.evaluation import BatchEvaluator
    from lowg_evolution.evolution import Evolution
    from lowg_evolution.run_config import load_run_config

    class FirstIndividualFails:  # fault injection on the real evaluator's results
        def __init__(self, task, policy, cfg):
            self.inner = BatchEvaluator(task, policy, threads=2, steps=cfg.steps)

        def evaluate(self, genomes, seeds):
            result = self.inner.evaluate(genomes, seeds)
            failures = result.failures.copy()
            failures[0, -1] = True
            return replace(result, failures=failures)

        def close(self):
            self.inner.close()

    config = load_run_config(None, task='moon', arch='snn', algo='ga', generations=2,
                             population=12, episodes=2, epoch=5, steps=30, seed=3,
                             final_episodes=2)
    Evolution(config, tmp_path / 'run', evaluator_factory=FirstIndividualFails).run(
        progress=False)
    saved = npz_arrays(tmp_path / 'run' / 'population_fitness.npz')['fitness']
    # generation 0: individual 0 is the first evaluated; generation 1: the first mutant,
    # row 1 after the elite, whose known fitness stays
    assert np.isnan(saved[0, 0]) and np.isfinite(saved[0, 1:]).all()
    assert np.isfinite(saved[1, 0]) and np.isnan(saved[1, 1]) and np.isfinite(saved[1, 2:]).all()


def test_resume_of_a_run_stopped_before_its_first_checkpoint(tmp_path, capsys):
    """Ctrl-C between config.yaml and the first checkpoint: --resume starts it over with
    its own settings, and a plain rerun points to --resume (issue 15 finding 3)."""
    straight, stopped = tmp_path / 'straight', tmp_path / 'stopped'
    assert evolve(straight, '--algo', 'ga', '--generations', '2') == 0
    stopped.mkdir()
    (stopped / 'config.yaml').write_bytes((straight / 'config.yaml').read_bytes())
    capsys.readouterr()
    assert evolve(stopped, '--algo', 'ga', '--generations', '2') == 2
    assert '--resume' in one_line_error(capsys)
    assert main(['--out', str(stopped), '--resume', '--no-progress']) == 0
    for name in ('best.npz', 'population_fitness.npz'):
        a, b = npz_arrays(straight / name), npz_arrays(stopped / name)
        assert all(a[k].tobytes() == b[k].tobytes() for k in a)
