"""Gait bags: lowg-record writes rosbag2 bags (MCAP and sqlite3) that rosbags reads back
with every topic, one message per control step, sim-time stamps and the headless values."""
import subprocess
import sys

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.interfaces import QosDurability
import yaml

from lowg_evolution.tools.record import main as record_main
from lowg_evolution.tools.record import run_gait
from lowg_rover_sim import bag as gait_bag
from lowg_rover_sim.rover_model import ACTUATED_JOINTS
from lowg_snn_controller import load_genome, make_policy, save_genome

STEPS = 50
SEED = 3


@pytest.fixture(scope='module')
def genome_file(tmp_path_factory):
    policy = make_policy('snn', 35, 13)
    genome = policy.init_genomes(np.random.default_rng(0), 1)[0]
    path = tmp_path_factory.mktemp('genome') / 'snn.npz'
    save_genome(path, genome, policy.description(), 'moon', 0.0)
    return path


@pytest.fixture(scope='module')
def headless(genome_file):
    record = load_genome(genome_file)
    return run_gait(record.policy(), record.genome, 'moon', STEPS, SEED)


@pytest.fixture(scope='module', params=['mcap', 'sqlite3'])
def recorded(request, genome_file, tmp_path_factory):
    out = tmp_path_factory.mktemp(request.param) / 'gait_bag'
    argv = ['--genome', str(genome_file), '--task', 'moon', '--steps', str(STEPS),
            '--seed', str(SEED), '--out', str(out)]
    if request.param == 'sqlite3':
        argv += ['--storage', 'sqlite3']
    assert record_main(argv) == 0
    return request.param, out


def test_headless_run_is_long_enough(headless):
    assert len(headless.frames) == STEPS, 'the test genome must survive the recorded steps'


def test_storage_and_metadata(recorded):
    storage, out = recorded
    meta = yaml.safe_load((out / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['storage_identifier'] == storage
    suffix = '.mcap' if storage == 'mcap' else '.db3'
    assert [p.suffix for p in out.iterdir() if p.name != 'metadata.yaml'] == [suffix]
    assert not [p for p in out.parent.iterdir() if p.name.startswith('.')], 'temp dir left'


def test_rosbags_reads_every_topic(recorded):
    _, out = recorded
    with AnyReader([out], default_typestore=gait_bag.typestore()) as reader:
        found = {c.topic: (c.msgtype, c.msgcount) for c in reader.connections}
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
        first = {}
        for connection, timestamp, raw in reader.messages():
            first.setdefault(connection.topic,
                             (timestamp, reader.deserialize(raw, connection.msgtype)))
    assert set(found) == set(gait_bag.TOPICS)
    for topic, msgtype in gait_bag.TOPICS.items():
        expected = 1 if topic == gait_bag.ROBOT_DESCRIPTION else STEPS
        assert found[topic] == (msgtype, expected), topic
    assert qos[gait_bag.ROBOT_DESCRIPTION][0].durability == QosDurability.TRANSIENT_LOCAL
    assert '<robot' in first[gait_bag.ROBOT_DESCRIPTION][1].data
    assert first[gait_bag.ODOM][1].header.frame_id == 'odom'
    assert first[gait_bag.ODOM][1].child_frame_id == 'base_link'
    transform = first[gait_bag.TF][1].transforms[0]
    assert (transform.header.frame_id, transform.child_frame_id) == ('odom', 'base_link')


def test_stamps_are_sim_time(recorded, headless):
    _, out = recorded
    bag = gait_bag.read_gait_bag(out)
    dt = 0.02
    expected = dt * np.arange(1, STEPS + 1)
    np.testing.assert_allclose(bag.time_s, expected, atol=1e-9)
    np.testing.assert_allclose(np.diff(bag.time_s), dt, atol=1e-9)
    np.testing.assert_allclose(bag.clock_s, expected, atol=1e-9)
    for topic in gait_bag.PER_STEP_TOPICS:
        np.testing.assert_array_equal(bag.timestamps_ns[topic],
                                      np.round(expected * 1e9).astype(np.int64))
    np.testing.assert_allclose(bag.time_s, [f.time_s for f in headless.frames], atol=1e-9)


def test_values_equal_headless_telemetry(recorded, headless):
    _, out = recorded
    bag = gait_bag.read_gait_bag(out)
    frames = headless.frames
    assert bag.joint_names == ACTUATED_JOINTS
    for field in ('joint_position', 'joint_velocity', 'joint_effort', 'imu_orientation_xyzw',
                  'imu_angular_velocity', 'imu_linear_acceleration', 'body_position',
                  'body_orientation_xyzw', 'body_linear_velocity', 'body_angular_velocity'):
        np.testing.assert_array_equal(getattr(bag, field),
                                      np.array([getattr(f, field) for f in frames]), field)
    np.testing.assert_array_equal(bag.commands, bag.joint_effort)
    np.testing.assert_array_equal(bag.tf_translation, bag.body_position)
    np.testing.assert_array_equal(bag.tf_rotation_xyzw, bag.body_orientation_xyzw)
    assert np.abs(bag.commands).max() > 0


def test_existing_out_refused_then_forced(tmp_path, headless):
    out = tmp_path / 'bag'
    gait_bag.write_gait_bag(out, headless.frames[:5])
    with pytest.raises(gait_bag.BagError, match='exists already'):
        gait_bag.write_gait_bag(out, headless.frames[:5])
    gait_bag.write_gait_bag(out, headless.frames[:7], storage='sqlite3', force=True)
    assert gait_bag.read_gait_bag(out).num_steps == 7
    assert sorted(p.name for p in tmp_path.iterdir()) == ['bag']


def test_bad_arguments(tmp_path, headless):
    with pytest.raises(gait_bag.BagError, match='storage'):
        gait_bag.write_gait_bag(tmp_path / 'a', headless.frames, storage='rosbag1')
    with pytest.raises(gait_bag.BagError, match='no frames'):
        gait_bag.write_gait_bag(tmp_path / 'b', [])
    with pytest.raises(gait_bag.BagError, match='not a rosbag2 bag'):
        gait_bag.read_gait_bag(tmp_path)
    assert not list(tmp_path.iterdir())


def _run_cli(*args):
    return subprocess.run([sys.executable, '-m', 'lowg_evolution.tools.record', *args],
                          capture_output=True, text=True, timeout=120)


def test_cli_missing_genome_is_one_line(tmp_path):
    done = _run_cli('--genome', str(tmp_path / 'nope.npz'), '--task', 'moon',
                    '--out', str(tmp_path / 'bag'))
    assert done.returncode != 0
    assert 'Traceback' not in done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and 'nope.npz' in lines[0]
    assert not (tmp_path / 'bag').exists()


def test_cli_corrupt_genome_is_one_line(tmp_path):
    bad = tmp_path / 'bad.npz'
    bad.write_bytes(b'not a zip')
    done = _run_cli('--genome', str(bad), '--out', str(tmp_path / 'bag'))
    assert done.returncode != 0 and 'Traceback' not in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1


def test_cli_genome_for_another_obs_size(tmp_path, capsys):
    policy = make_policy('snn', 27, 8)  # an Ant-sized controller
    path = tmp_path / 'ant.npz'
    save_genome(path, policy.init_genomes(np.random.default_rng(1), 1)[0],
                policy.description(), 'ant', 0.0)
    code = record_main(['--genome', str(path), '--task', 'moon', '--steps', '5',
                        '--out', str(tmp_path / 'bag')])
    err = capsys.readouterr().err
    assert code == 2
    assert 'observation 27 / action 8' in err and 'moon' in err
    assert not (tmp_path / 'bag').exists()


def test_cli_existing_out_needs_force(tmp_path, genome_file, capsys):
    out = tmp_path / 'bag'
    argv = ['--genome', str(genome_file), '--steps', '3', '--out', str(out)]
    assert record_main(argv) == 0
    assert 'recorded 3 steps' in capsys.readouterr().out
    assert record_main(argv) == 2
    assert '--force' in capsys.readouterr().err
    assert record_main(argv + ['--force']) == 0


def test_cli_benchmark_task_refused(tmp_path, capsys):
    policy = make_policy('snn', 105, 8)  # Ant-v5's sizes
    path = tmp_path / 'ant.npz'
    save_genome(path, policy.init_genomes(np.random.default_rng(1), 1)[0],
                policy.description(), 'ant', 0.0)
    assert record_main(['--genome', str(path), '--out', str(tmp_path / 'bag')]) == 2
    assert 'rover tasks only' in capsys.readouterr().err
    assert not (tmp_path / 'bag').exists()
