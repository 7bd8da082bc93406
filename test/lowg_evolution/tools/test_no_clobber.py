"""No file the tools did not write is destroyed (issue 22 part 3): ``lowg-record --force``
replaces only a bag; ``lowg-render`` overwrites a video only with ``--force`` and writes
it with the user's usual permissions."""
import os
from pathlib import Path
import stat

import numpy as np
import pytest

from lowg_evolution.tools import render
from lowg_evolution.tools.record import main as record_main
from lowg_rover_sim import bag as gait_bag
from lowg_rover_sim.tasks import make_task
from lowg_snn_controller import make_policy, save_genome


@pytest.fixture(scope='module')
def genome_file(tmp_path_factory):
    policy = make_policy('snn', 35, 13)
    path = tmp_path_factory.mktemp('genome') / 'snn.npz'
    save_genome(path, policy.init_genomes(np.random.default_rng(0), 1)[0],
                policy.description(), 'moon', 0.0)
    return path


def record(genome_file, out, *extra):
    return record_main(['--genome', str(genome_file), '--task', 'moon', '--steps', '4',
                        '--out', str(out), *extra])


def one_line_error(capsys) -> str:
    err = capsys.readouterr().err
    assert 'Traceback' not in err
    lines = [line for line in err.strip().splitlines() if line]
    assert len(lines) == 1, err
    return lines[0]


def _tree(path: Path) -> dict:
    return {str(p.relative_to(path)): p.read_bytes() if p.is_file() else None
            for p in sorted(path.rglob('*'))}


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_force_replaces_a_bag(genome_file, tmp_path, capsys, storage):
    out = tmp_path / 'gait_bag'
    assert record(genome_file, out, '--storage', storage) == 0
    names = sorted(p.name for p in out.iterdir())
    assert 'metadata.yaml' in names and len(names) == 2, names  # what a bag holds
    assert record(genome_file, out) == 2
    assert 'pass --force' in one_line_error(capsys)
    assert record(genome_file, out, '--force', '--storage', 'mcap') == 0
    assert gait_bag.read_gait_bag(out).storage == 'mcap'
    assert sorted(p.name for p in tmp_path.iterdir()) == ['gait_bag']


@pytest.mark.parametrize('extra', ['notes.txt', 'subdir', 'no-metadata', 'link'])
def test_force_refuses_a_directory_that_is_not_a_bag(genome_file, tmp_path, capsys, extra):
    out = tmp_path / 'gait_bag'
    assert record(genome_file, out) == 0
    if extra == 'notes.txt':
        (out / 'notes.txt').write_text('my notes')
    elif extra == 'subdir':
        (out / 'subdir').mkdir()
    elif extra == 'no-metadata':
        (out / 'metadata.yaml').unlink()
    else:
        (out / 'extra.mcap').symlink_to(tmp_path / 'elsewhere')
    before = _tree(out)
    capsys.readouterr()
    assert record(genome_file, out, '--force') == 2
    line = one_line_error(capsys)
    assert 'is not a bag' in line and 'replaces only a bag' in line
    assert _tree(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ['gait_bag']


def test_force_refuses_a_user_directory_and_a_plain_file(genome_file, tmp_path, capsys):
    mine = tmp_path / 'mine'
    mine.mkdir()
    (mine / 'thesis.tex').write_text('years of work')
    assert record(genome_file, mine, '--force') == 2
    assert 'is not a bag' in one_line_error(capsys)
    assert (mine / 'thesis.tex').read_text() == 'years of work'
    plain = tmp_path / 'file'
    plain.write_text('data')
    assert record(genome_file, plain, '--force') == 2
    assert 'is a file, not a bag directory' in one_line_error(capsys)
    assert plain.read_text() == 'data'
    assert sorted(p.name for p in tmp_path.iterdir()) == ['file', 'mine']


def test_write_gait_bag_refuses_too(tmp_path):
    frames = _frames()
    mine = tmp_path / 'mine'
    mine.mkdir()
    (mine / 'a.txt').write_text('x')
    with pytest.raises(gait_bag.BagError, match='is not a bag'):
        gait_bag.write_gait_bag(mine, frames, force=True)
    assert (mine / 'a.txt').read_text() == 'x'


def _frames():
    from lowg_evolution.tools.record import run_gait

    policy = make_policy('snn', 35, 13)
    genome = policy.init_genomes(np.random.default_rng(0), 1)[0]
    return run_gait(policy, genome, 'moon', 3, 0).frames


# -- lowg-render ----------------------------------------------------------------------------

def _states():
    task = make_task('moon')
    return task, np.tile(task.model.qpos0, (2, 1))


def test_render_refuses_an_existing_video_without_force(tmp_path, capsys):
    out = tmp_path / 'gait.gif'
    out.write_bytes(b'my video')
    code = render.main(['--bag', str(tmp_path), '--task', 'moon', '--out', str(out)])
    assert code == 2
    line = one_line_error(capsys)
    assert 'exists already' in line and '--force' in line
    assert out.read_bytes() == b'my video'
    folder = tmp_path / 'dir.gif'
    folder.mkdir()
    assert render.main(['--bag', str(tmp_path), '--task', 'moon', '--out', str(folder),
                        '--force']) == 2
    assert 'is a directory' in one_line_error(capsys)
    task, states = _states()
    with pytest.raises(render.UserError, match='exists already'):
        render.render_qpos(task, states, out, width=32, height=32)
    assert out.read_bytes() == b'my video'


def _gl_works() -> bool:
    return render.gl_error() is None


@pytest.mark.skipif(not _gl_works(), reason='no offscreen OpenGL in this process')
@pytest.mark.parametrize('mask', [0o022, 0o002, 0o077])
def test_render_writes_with_the_users_permissions_and_force_overwrites(tmp_path, mask):
    task, states = _states()
    out = tmp_path / 'gait.gif'
    previous = os.umask(mask)
    try:
        render.render_qpos(task, states, out, width=32, height=32)
        assert stat.S_IMODE(out.stat().st_mode) == 0o666 & ~mask
        out.write_bytes(b'old')
        render.render_qpos(task, states, out, width=32, height=32, force=True)
        assert out.read_bytes() != b'old'
        assert stat.S_IMODE(out.stat().st_mode) == 0o666 & ~mask
    finally:
        os.umask(previous)
    assert sorted(p.name for p in tmp_path.iterdir()) == ['gait.gif']


def test_a_video_that_appears_while_rendering_is_not_overwritten(tmp_path):
    """The no-clobber rename itself: a name taken between the check and the end stays."""
    out = tmp_path / 'gait.gif'
    writer = render._VideoWriter(out, 25.0)
    writer.gif_frames.append(np.zeros((16, 16, 3), dtype=np.uint8))
    out.write_bytes(b'appeared')
    with pytest.raises(render.UserError, match='appeared while rendering'):
        writer.close()
    assert out.read_bytes() == b'appeared'
    assert sorted(p.name for p in tmp_path.iterdir()) == ['gait.gif']
