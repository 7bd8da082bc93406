"""lowg-render: offscreen GIF/MP4 of a gait from a bag (replayed) or a genome (run)."""
import os
import subprocess
import sys

import imageio.v3 as iio
import numpy as np
import pytest

from lowg_evolution.tools import render
from lowg_evolution.tools.record import main as record_main
from lowg_rover_sim.bag import read_gait_bag
from lowg_rover_sim.tasks import make_task
from lowg_snn_controller import make_policy, save_genome

STEPS = 12
W, H = 64, 48


def _gl_unavailable() -> str | None:
    if render.gl_error() is None:
        return None
    reasons = {b: render.probe_backend(b) for b in render.GL_BACKENDS}
    if any(why is None for why in reasons.values()):
        return None  # lowg-render re-runs itself under the backend that works
    return 'no offscreen OpenGL backend works here (run make render-deps): ' + '; '.join(
        f'{b}: {why}' for b, why in reasons.items())


_NO_GL = _gl_unavailable()
needs_gl = pytest.mark.skipif(_NO_GL is not None, reason=str(_NO_GL))


@pytest.fixture(scope='module')
def genome_file(tmp_path_factory):
    policy = make_policy('snn', 35, 13)
    path = tmp_path_factory.mktemp('genome') / 'snn.npz'
    save_genome(path, policy.init_genomes(np.random.default_rng(0), 1)[0],
                policy.description(), 'moon', 0.0)
    return path


@pytest.fixture(scope='module')
def bag_dir(genome_file, tmp_path_factory):
    out = tmp_path_factory.mktemp('bag') / 'gait_bag'
    assert record_main(['--genome', str(genome_file), '--task', 'moon', '--steps', str(STEPS),
                        '--seed', '1', '--out', str(out)]) == 0
    return out


def test_bag_replay_states_equal_the_run(genome_file, bag_dir):
    task = make_task('moon')
    from_bag = render.qpos_from_bag(task, read_gait_bag(bag_dir))
    _, from_run = render.qpos_from_genome(genome_file, 'moon', STEPS, 1)
    assert from_bag.shape == (STEPS, task.model.nq)
    np.testing.assert_array_equal(from_bag, from_run)


@needs_gl
def test_gif_from_bag(bag_dir, tmp_path, capsys):
    out = tmp_path / 'gait.gif'
    code = render.main(['--bag', str(bag_dir), '--task', 'moon', '--out', str(out),
                        '--width', str(W), '--height', str(H), '--fps', '25'])
    assert code == 0, capsys.readouterr().err
    frames = iio.imread(out, index=None)
    assert frames.shape[:3] == (STEPS // 2, H, W)  # 50 Hz control, every 2nd step
    assert sorted(p.name for p in tmp_path.iterdir()) == ['gait.gif']


@needs_gl
def test_mp4_from_genome(genome_file, tmp_path, capsys):
    out = tmp_path / 'gait.mp4'
    code = render.main(['--genome', str(genome_file), '--out', str(out), '--steps', '8',
                        '--seed', '1', '--width', str(W), '--height', str(H), '--fps', '50'])
    assert code == 0, capsys.readouterr().err
    frames = iio.imread(out, index=None)
    assert frames.shape == (8, H, W, 3)
    assert sorted(p.name for p in tmp_path.iterdir()) == ['gait.mp4']


def _rover_pixels(shot):
    """(count, centre x, centre y) of the rover's orange limbs (red well above blue)."""
    ys, xs = np.nonzero(shot[..., 0] - shot[..., 2] > 100)
    return len(xs), (xs.mean() if len(xs) else np.nan), (ys.mean() if len(ys) else np.nan)


@needs_gl
def test_camera_follows_the_rover(genome_file, tmp_path):
    """The rover stays in the middle of the frame, wherever it walks (5 m further on the
    same state gives the same picture of it)."""
    task = make_task('moon')
    _, qpos = render.qpos_from_genome(genome_file, 'moon', STEPS, 1)
    moved = qpos.copy()
    moved[:, 0] += 5.0
    seen = []
    for states, name in ((qpos, 'a.gif'), (moved, 'b.gif')):
        done = render.render_qpos(task, states[-1:], tmp_path / name, width=160, height=120)
        assert done['frames'] == 1
        shot = iio.imread(tmp_path / name, index=None)[0, ..., :3].astype(float)
        count, x, y = _rover_pixels(shot)
        assert count > 50, 'the rover is not in the picture'
        assert 50 < x < 110 and 30 < y < 100, (x, y)
        seen.append((count, x, y))
    np.testing.assert_allclose(seen[0], seen[1], rtol=0.1, atol=3)


def _run_cli(*args, env=None):
    return subprocess.run([sys.executable, '-m', 'lowg_evolution.tools.render', *args],
                          capture_output=True, text=True, timeout=120,
                          env=dict(os.environ, **(env or {})))


def test_cli_missing_genome_is_one_line(tmp_path):
    done = _run_cli('--genome', str(tmp_path / 'nope.npz'), '--out', str(tmp_path / 'g.gif'))
    assert done.returncode != 0
    assert 'Traceback' not in done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and 'nope.npz' in lines[0]
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize('argv, message', [
    (['--bag', 'somewhere', '--out', 'g.gif'], '--task is required'),
    (['--bag', 'somewhere', '--task', 'moon', '--out', 'g.avi'], 'unknown video type'),
    (['--bag', '{tmp}', '--task', 'moon', '--out', '{tmp}/g.gif'], 'not a rosbag2 bag'),
])
def test_cli_user_errors(argv, message, tmp_path, capsys):
    argv = [a.format(tmp=tmp_path) for a in argv]
    assert render.main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / 'g.gif').exists()


@needs_gl
def test_cli_without_mujoco_gl_finds_a_backend(bag_dir, tmp_path):
    """With MUJOCO_GL unset (mujoco then tries GLFW, which needs a display) lowg-render
    still renders offscreen."""
    env = {k: v for k, v in os.environ.items() if k not in ('MUJOCO_GL', 'PYOPENGL_PLATFORM')}
    env.pop('DISPLAY', None)
    out = tmp_path / 'g.gif'
    done = subprocess.run([sys.executable, '-m', 'lowg_evolution.tools.render', '--bag',
                           str(bag_dir), '--task', 'moon', '--out', str(out), '--width', '32',
                           '--height', '32'], capture_output=True, text=True, timeout=120,
                          env=env)
    assert done.returncode == 0, done.stderr
    assert iio.imread(out, index=None).shape[1:3] == (32, 32)


def test_no_gl_backend_is_one_clear_line(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(render, 'gl_error', lambda: 'EGLError: no display')
    monkeypatch.setattr(render, 'probe_backend', lambda backend: f'{backend} missing')
    monkeypatch.delenv(render._REEXEC_FLAG, raising=False)
    code = render.main(['--bag', str(tmp_path), '--task', 'moon', '--out',
                        str(tmp_path / 'g.gif')])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert 'no offscreen OpenGL backend works' in err and 'make render-deps' in err
    assert 'osmesa missing' in err
