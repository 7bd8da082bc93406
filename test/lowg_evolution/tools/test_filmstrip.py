"""The filmstrip shows the episode whose gait metrics lead a run's final.json."""
import json

import imageio.v3 as iio
import pytest

from lowg_evolution.evolve_cli import main as evolve_main
from lowg_evolution.tools import filmstrip, render


@pytest.fixture(scope='module')
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp('film') / 'run'
    assert evolve_main(['--task', 'moon', '--arch', 'mlp', '--algo', 'de', '--generations', '1',
                        '--population', '12', '--episodes', '1', '--steps', '40',
                        '--final-episodes', '3', '--threads', '1', '--no-progress',
                        '--fitness', 'walk', '--out', str(out)]) == 0
    return out


def test_the_episode_is_the_first_final_test_episode(run_dir):
    task, states = filmstrip.episode_states(run_dir)
    first = json.loads((run_dir / 'final.json').read_text())['gait']['episodes'][0]
    assert len(states) == first['steps'] + 1
    assert states[-1][0] - states[0][0] == first['distance_m']
    assert task.world.reward.survival_reward == 0.0  # the run's regime (walk)


@pytest.mark.skipif(render.gl_error() is not None, reason='no offscreen OpenGL here')
def test_the_strip_is_one_png_of_six_frames(run_dir, tmp_path):
    out = filmstrip.filmstrip_of_run(run_dir, tmp_path / 'strip.png')
    image = iio.imread(out)
    assert image.shape == (150, 6 * 200 + 5 * filmstrip.GAP_PX, 3)
    assert oct(out.stat().st_mode & 0o777) != oct(0o600)


def test_without_an_offscreen_mujoco_gl_the_report_renders_in_a_child_with_egl(run_dir,
                                                                              tmp_path,
                                                                              monkeypatch):
    """Unset, or GLFW (which aborts the process without a display: libc++abi), MUJOCO_GL
    makes the report's filmstrip render in a child process with egl: the report goes on,
    with the picture where egl works and a one-line reason where it does not."""
    from types import SimpleNamespace

    from lowg_evolution.study.behaviour import filmstrip as report_filmstrip

    monkeypatch.delenv('DISPLAY', raising=False)
    monkeypatch.delenv('WAYLAND_DISPLAY', raising=False)
    for value in (None, 'glfw'):
        if value is None:
            monkeypatch.delenv('MUJOCO_GL', raising=False)
        else:
            monkeypatch.setenv('MUJOCO_GL', value)
        out = tmp_path / f'strip-{value}.png'
        why = report_filmstrip(SimpleNamespace(directory=run_dir), out)
        if render.probe_backend('egl') is None:
            assert why is None, why
            assert iio.imread(out).shape[0] == 150
        else:
            assert why and '\n' not in why, why
            assert not out.exists()
