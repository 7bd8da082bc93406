"""Genome files: round trip and every kind of bad file."""
import json
import zipfile

import numpy as np
import pytest

from lowg_snn_controller import (
    GenomeFileError,
    GenomeRecord,
    load_genome,
    make_policy,
    save_genome,
)


@pytest.fixture
def saved(tmp_path):
    policy = make_policy('snn', 6, 2)
    genome = policy.init_genomes(np.random.default_rng(0), 1)[0]
    path = save_genome(tmp_path / 'best.npz', genome, policy.description(), 'moon', 123.5,
                       extra={'generation': 7})
    return path, policy, genome


def arrays_of(path):
    with np.load(path, allow_pickle=False) as archive:
        return {k: archive[k] for k in archive.files}


def rewrite(path, **changes):
    arrays = arrays_of(path)
    for key, value in changes.items():
        if value is None:
            arrays.pop(key)
        else:
            arrays[key] = value
    np.savez(path, **arrays)


def test_round_trip(saved, tmp_path):
    path, policy, genome = saved
    assert sorted(p.name for p in tmp_path.iterdir()) == ['best.npz']  # no temp files left
    record = load_genome(path)
    assert isinstance(record, GenomeRecord)
    assert np.array_equal(record.genome, genome) and record.genome.dtype == np.float64
    assert record.task == 'moon' and record.fitness == 123.5 and record.format_version == 1
    assert record.description == policy.description()
    assert int(record.extra['generation']) == 7
    rebuilt = record.policy()
    assert rebuilt.genome_size == policy.genome_size
    arrays = arrays_of(path)
    assert arrays['description'].dtype.kind == 'U' and arrays['task'].dtype.kind == 'U'
    assert arrays['format_version'] == 1
    # overwriting is atomic and replaces the content
    save_genome(path, genome * 0.5, policy.description(), 'mars', -1.0)
    assert load_genome(path).task == 'mars'


def expect_error(path, pattern):
    with pytest.raises(GenomeFileError, match=pattern) as info:
        load_genome(path)
    assert '\n' not in str(info.value)
    assert isinstance(info.value, ValueError)


def test_missing_path(tmp_path):
    expect_error(tmp_path / 'nope.npz', 'no such genome file')


def test_not_a_zip(tmp_path):
    path = tmp_path / 'text.npz'
    path.write_text('hello')
    expect_error(path, 'not an npz')
    np.save(tmp_path / 'plain.npy', np.zeros(3))
    expect_error(tmp_path / 'plain.npy', 'not an npz')


def test_truncated(saved):
    path = saved[0]
    data = path.read_bytes()
    path.write_bytes(data[:len(data) // 2])
    expect_error(path, 'truncated or corrupt')


def test_corrupt_member(saved):
    path = saved[0]
    data = bytearray(path.read_bytes())
    with zipfile.ZipFile(path) as archive:
        info = archive.getinfo('genome.npy')
    start = info.header_offset + 30 + len(info.filename) + len(info.extra) + 200
    data[start:start + 16] = b'\x00' * 16
    path.write_bytes(bytes(data))
    expect_error(path, 'truncated or corrupt')


def test_object_arrays(saved):
    path = saved[0]
    arrays = arrays_of(path)
    arrays['description'] = np.array([{'arch': 'snn'}], dtype=object)
    np.savez(path, **arrays)
    expect_error(path, 'object')


def test_missing_keys(saved):
    rewrite(saved[0], fitness=None)
    expect_error(saved[0], r"missing keys \['fitness'\]")


def test_wrong_genome_size(saved):
    rewrite(saved[0], genome=saved[2][:-1])
    expect_error(saved[0], f'genome has {saved[1].genome_size - 1} genes, expected '
                           f'{saved[1].genome_size}')


def test_non_finite_genome(saved):
    genome = saved[2].copy()
    genome[3] = np.nan
    rewrite(saved[0], genome=genome)
    expect_error(saved[0], 'non-finite')


def test_non_finite_fitness(saved):
    rewrite(saved[0], fitness=np.array(np.inf))
    expect_error(saved[0], 'fitness is non-finite')


def test_unknown_format_version(saved):
    rewrite(saved[0], format_version=np.array(2))
    expect_error(saved[0], 'unknown format_version 2, expected 1')


def test_bad_description_json(saved):
    rewrite(saved[0], description=np.array('{"arch": "snn",'))
    expect_error(saved[0], 'description is not valid JSON')


def test_description_of_unknown_architecture(saved):
    description = dict(saved[1].description(), arch='cnn')
    rewrite(saved[0], description=np.array(json.dumps(description)))
    expect_error(saved[0], 'invalid architecture description')


def test_save_rejects_bad_input(tmp_path):
    policy = make_policy('mlp', 3, 1)
    genome = policy.init_genomes(np.random.default_rng(0), 1)[0]
    with pytest.raises(GenomeFileError, match='genes, expected'):
        save_genome(tmp_path / 'g.npz', genome[:-2], policy.description(), 'moon', 1.0)
    with pytest.raises(GenomeFileError, match='fitness must be finite'):
        save_genome(tmp_path / 'g.npz', genome, policy.description(), 'moon', float('nan'))
    with pytest.raises(GenomeFileError, match='object array'):
        save_genome(tmp_path / 'g.npz', genome, policy.description(), 'moon', 1.0,
                    extra={'bad': np.array([None], dtype=object)})
    assert list(tmp_path.iterdir()) == []
