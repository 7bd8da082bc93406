"""A bag records the task it was recorded on, and lowg-render replays it on that task only
(issue 22, part 5): a --task that differs is refused in one line, before any rendering."""
import shutil

import numpy as np
import pytest
import yaml


def one_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = [line for line in err.strip().splitlines() if line]
    assert len(lines) == 1 and 'Traceback' not in err, err
    return lines[0]


@pytest.fixture(scope='module')
def moon_bag(tmp_path_factory):
    from lowg_evolution.tools.record import main as record_main
    from lowg_snn_controller import make_policy, save_genome

    root = tmp_path_factory.mktemp('bag')
    policy = make_policy('snn', 35, 13)
    genome = save_genome(root / 'g.npz', policy.init_genomes(np.random.default_rng(0), 1)[0],
                         policy.description(), 'moon', 0.0)
    out = root / 'gait_bag'
    assert record_main(['--genome', str(genome), '--task', 'moon', '--steps', '6',
                        '--out', str(out)]) == 0
    return out


def test_a_bag_records_its_task_and_render_refuses_another(moon_bag, tmp_path, capsys):
    from lowg_evolution.tools import render
    from lowg_rover_sim.bag import read_gait_bag, recorded_task, replay_task

    assert read_gait_bag(moon_bag).task == 'moon' and recorded_task(moon_bag) == 'moon'
    metadata = yaml.safe_load((moon_bag / 'metadata.yaml').read_text())
    assert metadata['rosbag2_bagfile_information']['custom_data'] == {'lowg.task': 'moon'}
    assert replay_task(moon_bag, None) == 'moon' and replay_task(moon_bag, 'moon') == 'moon'
    capsys.readouterr()
    out = tmp_path / 'gait.gif'
    assert render.main(['--bag', str(moon_bag), '--task', 'mars', '--out', str(out)]) == 2
    line = one_line(capsys)
    assert "was recorded on 'moon', not 'mars'" in line and not out.exists()
    old = tmp_path / 'old_bag'  # a bag from before the task was recorded
    shutil.copytree(moon_bag, old)
    del metadata['rosbag2_bagfile_information']['custom_data']
    (old / 'metadata.yaml').write_text(yaml.safe_dump(metadata))
    assert read_gait_bag(old).task is None and replay_task(old, 'mars') == 'mars'
    assert render.main(['--bag', str(old), '--out', str(out)]) == 2
    assert 'does not record its task' in one_line(capsys) and not out.exists()
