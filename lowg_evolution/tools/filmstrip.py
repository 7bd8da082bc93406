"""A gait in one small picture: a few frames of a run's best genome, side by side.

``python -m lowg_evolution.tools.filmstrip RUN_DIR OUT.png [--frames 6]``

The episode is the run's first final-test episode (the seed ``episode_seeds(run seed, 0,
final_episodes, 2)[0]``, the run's task definition and reset noise), stepped as the
headless evaluation steps it (one environment, the same controller rows), so the
filmstrip shows the episode whose gait metrics lead the run's ``final.json``. Frames are
evenly spaced from the first to the last control step, rendered offscreen by the same
camera and floor as ``lowg-render`` (``MUJOCO_GL``: egl, or osmesa), and written as one
PNG (write then rename).
"""
import argparse
import os
from pathlib import Path
import sys

import numpy as np

from lowg_evolution.evaluation import episode_seeds
from lowg_evolution.run_config import load_run_config
from lowg_rover_sim.base.atomic_write import AtomicFile

os.environ.setdefault('MUJOCO_GL', 'egl')  # as lowg-render; only before mujoco is imported
os.environ.setdefault('PYOPENGL_PLATFORM', os.environ['MUJOCO_GL'])

PURPOSE_FINAL = 2
GAP_PX = 4


def episode_states(run_dir: Path, steps: int | None = None):
    """(task, (T, nq) qpos after reset and after every control step) of the run's first
    final-test episode."""
    from lowg_rover_sim.vec_env import make_vec
    from lowg_snn_controller import load_genome
    from lowg_snn_controller.policy import RowController

    run_dir = Path(run_dir)
    config = load_run_config(run_dir / 'config.yaml')
    record = load_genome(run_dir / 'best.npz')
    policy = record.policy()
    definition = config.task_definition()
    seed = int(episode_seeds(config.seed, 0, config.final_episodes, PURPOSE_FINAL)[0])
    env = make_vec(config.task if definition.is_default else definition, 1, num_threads=1,
                   reset_noise_scale=config.reset_noise_scale, autoreset=False)
    try:
        obs, _ = env.reset(seed=[seed])
        controller = RowController(policy, record.genome[None], 1)
        states = [env.buffers.qpos[0].copy()]
        limit = min(steps or config.steps or env.task.max_episode_steps,
                    config.steps or env.task.max_episode_steps)
        for _ in range(limit):
            obs, *_ = env.step(controller.act(obs))
            states.append(env.buffers.qpos[0].copy())  # an ending step shows the fall
            if env.episode_done[0]:
                break
        return env.task, np.array(states)
    finally:
        env.close()


def render_strip(task, states: np.ndarray, out: Path, *, frames: int = 6, width: int = 200,
                 height: int = 150) -> Path:
    """Render ``frames`` evenly spaced states of ``states`` side by side into ``out``."""
    import imageio.v3 as iio
    import mujoco

    from lowg_evolution.tools.render import _camera, _rover_render_model

    picks = np.unique(np.linspace(0, len(states) - 1, max(1, frames)).round().astype(int))
    model = _rover_render_model(task)
    model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), width)
    model.vis.global_.offheight = max(int(model.vis.global_.offheight), height)
    data = mujoco.MjData(model)
    camera = _camera(model, task.main_body)
    renderer = mujoco.Renderer(model, height, width)
    images = []
    try:
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        for k in picks:
            data.qpos[:] = states[k]
            data.qvel[:] = 0.0
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=camera)
            images.append(renderer.render().copy())
    finally:
        renderer.close()
    gap = np.full((height, GAP_PX, 3), 255, dtype=np.uint8)
    strip = np.concatenate([part for image in images for part in (image, gap)][:-1], axis=1)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with AtomicFile(out, suffix='.png', fsync=False) as staged:
        iio.imwrite(staged.path, strip)
    return out


def filmstrip_of_run(run_dir: Path, out: Path, frames: int = 6) -> Path:
    """The filmstrip of a run directory's best genome (see the module docstring)."""
    task, states = episode_states(run_dir)
    return render_strip(task, states, out, frames=frames)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='python -m lowg_evolution.tools.filmstrip',
                                     description=__doc__.split('\n\n')[0])
    parser.add_argument('run_dir', type=Path)
    parser.add_argument('out', type=Path)
    parser.add_argument('--frames', type=int, default=6)
    args = parser.parse_args(argv)
    for name in ('config.yaml', 'best.npz'):
        if not (args.run_dir / name).is_file():
            print(f'filmstrip: error: {args.run_dir} holds no {name}: not a lowg-evolve run '
                  'directory', file=sys.stderr)
            return 2
    if args.frames < 1:
        print(f'filmstrip: error: --frames must be >= 1, got {args.frames}', file=sys.stderr)
        return 2
    print(filmstrip_of_run(args.run_dir, args.out, args.frames))
    return 0


if __name__ == '__main__':
    sys.exit(main())
