"""``lowg-render``: an offscreen video of a gait, from a genome or from a recorded bag.

    lowg-render --genome best.npz --task moon --out gait.mp4 [--steps N --seed S]
    lowg-render --bag gait_bag --task moon --out gait.gif [--width W --height H --fps F]
                [--force]

From a genome the gait is run headless exactly as ``lowg-record`` runs it; from a bag the
recorded states are replayed (``qpos_from_telemetry`` + ``mj_forward`` per frame, no
re-simulation), on the task the bag was recorded on (its metadata.yaml says which:
``--task`` may be left out, and a ``--task`` that differs is refused in one line; a bag
that does not record its task, written before bags did, needs ``--task``). The camera
follows the rover: the model's ``track`` camera where there is one (the rover: a side view
tracking the centre of mass), else a tracking free camera on the task's main body. For
the rover the floor gets a checker texture so that motion shows.

Output by extension: ``.mp4`` (H.264 through imageio-ffmpeg) or ``.gif``; the file is
written beside its target and renamed into place, with the user's usual permissions
(``0666 & ~umask``). An existing ``--out`` is replaced only with ``--force`` (and never a
directory); without it the command ends in one line before rendering, and a file that
appears there while it renders is not overwritten either. One frame is taken every
``round(control rate / fps)`` control steps and the video plays in real time.

OpenGL: rendering is offscreen through ``MUJOCO_GL`` (``egl`` by default, then
``osmesa``). When the backend of this process cannot make a context, the other ones are
probed in a subprocess and the command re-runs itself with the first that works; if none
does, it says so in one line (``make render-deps`` installs the system libraries).

A tool on top (``lowg_evolution.tools``): from a genome it runs a controller in the
simulator (as ``lowg-record``); from a bag it needs only the simulator (the bag reader
and the model). The executable stays ``ros2 run lowg_rover_sim render``.
"""
import os

os.environ.setdefault('MUJOCO_GL', 'egl')  # only effective if mujoco is not imported yet

import argparse  # noqa: E402
from pathlib import Path  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import warnings  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from lowg_rover_sim.base.atomic_write import AtomicFile  # noqa: E402
from lowg_rover_sim.base.cli import cli_errors, ros_args_stripped, UserError  # noqa: E402
from lowg_rover_sim.config import DEFAULT_EPISODE_STEPS  # noqa: E402
from lowg_rover_sim.tasks import TASKS  # noqa: E402

GL_BACKENDS = ('egl', 'osmesa')
VIDEO_EXTENSIONS = ('.mp4', '.gif')
_REEXEC_FLAG = 'LOWG_RENDER_GL_CHOSEN'
_PROBE = ('import mujoco; mujoco.Renderer(mujoco.MjModel.from_xml_string("<mujoco/>"), '
          '16, 16).close()')


def active_gl_backend() -> str:
    """The MUJOCO_GL value mujoco was imported with ('' = its platform default)."""
    try:
        from mujoco.rendering.classic import gl_context

        return str(getattr(gl_context, '_MUJOCO_GL', os.environ.get('MUJOCO_GL', '')))
    except ImportError:
        return os.environ.get('MUJOCO_GL', '')


def gl_error() -> str | None:
    """None if this process can make an offscreen GL context, else the reason (one line)."""
    try:
        with warnings.catch_warnings():  # glfw warns before it fails without a display
            warnings.simplefilter('ignore')
            mujoco.Renderer(mujoco.MjModel.from_xml_string('<mujoco/>'), 16, 16).close()
    except Exception as error:  # noqa: BLE001 - every backend fails its own way
        return f'{type(error).__name__}: {error}'.replace('\n', ' ')
    return None


def probe_backend(backend: str, timeout_s: float = 60.0) -> str | None:
    """None if ``MUJOCO_GL=backend`` makes a context in a fresh interpreter, else why."""
    env = dict(os.environ, MUJOCO_GL=backend, PYOPENGL_PLATFORM=backend)
    try:
        done = subprocess.run([sys.executable, '-c', _PROBE], env=env, capture_output=True,
                              text=True, timeout=timeout_s)
    except (OSError, subprocess.TimeoutExpired) as error:
        return str(error)
    if done.returncode == 0:
        return None
    lines = [line for line in done.stderr.strip().splitlines() if line.strip()]
    return lines[-1] if lines else f'exit status {done.returncode}'


def _rover_render_model(task):
    """The rover's model with a checker floor (same qpos layout); else the task's model."""
    from lowg_rover_sim.rover_model import build_rover_spec

    world, sim = getattr(task, 'world', None), getattr(task, 'sim', None)
    if world is None or sim is None:
        return task.model
    spec = build_rover_spec(world.gravity_mps2, sim)
    spec.compiler.discardvisual = False  # else the compiler drops the new material
    spec.add_texture(name='lowg_grid', type=mujoco.mjtTexture.mjTEXTURE_2D,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, rgb1=[1.0, 0.95, 0.9],
                     rgb2=[0.7, 0.66, 0.62], width=512, height=512)
    material = spec.add_material(name='lowg_grid', texrepeat=[1, 1], texuniform=True)
    material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = 'lowg_grid'
    spec.geom('floor').material = 'lowg_grid'
    model = spec.compile()
    if (model.nq, model.nv, model.ngeom) != (task.model.nq, task.model.nv, task.model.ngeom):
        return task.model
    return model


def _camera(model, main_body: int):
    camera_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, 'track')
    if camera_id >= 0:
        return camera_id
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
    camera.trackbodyid = int(main_body)
    camera.distance = 3.0 * float(model.stat.extent)
    camera.elevation = -20.0
    camera.azimuth = 90.0
    return camera


def check_video_out(out: Path, force: bool) -> None:
    """Refuse (UserError, one line) an ``out`` that exists, unless ``force`` and it is a
    file (a directory is never replaced)."""
    out = Path(out)
    if out.is_dir():
        raise UserError(f'--out {out} is a directory, expected a video file')
    if (out.exists() or out.is_symlink()) and not force:
        raise UserError(f'--out {out} exists already; pass --force to overwrite it')


class _VideoWriter:
    """Frames to a temporary file beside ``out`` (same extension), renamed on close
    (:class:`~lowg_rover_sim.base.atomic_write.AtomicFile`, no fsync); without ``force`` an
    ``out`` that exists by then is left alone (UserError)."""

    def __init__(self, out: Path, fps: float, force: bool = False):
        import imageio.v2 as iio

        self.out, self.fps, self.count = out, fps, 0
        out.parent.mkdir(parents=True, exist_ok=True)
        self.staged = AtomicFile(out, suffix=out.suffix, fsync=False, overwrite=force)
        self.tmp = self.staged.path
        self.gif_frames = []
        self.writer = None
        if out.suffix == '.mp4':
            self.writer = iio.get_writer(self.tmp, format='FFMPEG', mode='I', fps=fps,
                                         codec='libx264', pixelformat='yuv420p',
                                         macro_block_size=2, ffmpeg_log_level='error')

    def append(self, frame: np.ndarray) -> None:
        if self.writer is not None:
            self.writer.append_data(frame)
        else:
            self.gif_frames.append(frame.copy())
        self.count += 1

    def close(self) -> Path:
        if self.writer is not None:
            self.writer.close()
        else:
            import imageio.v3 as iio3

            iio3.imwrite(self.tmp, np.stack(self.gif_frames), extension='.gif',
                         duration=1000.0 / self.fps, loop=0)
        try:
            return self.staged.commit()
        except FileExistsError:
            raise UserError(f'--out {self.out} appeared while rendering; not overwritten '
                            '(pass --force to overwrite it)') from None

    def abort(self) -> None:
        if self.writer is not None:
            try:
                self.writer.close()
            except Exception:  # noqa: BLE001 - already failing; the temp file goes anyway
                pass
        self.staged.discard()


def render_qpos(task, qpos_frames, out, *, width: int = 640, height: int = 480,
                fps: float | None = None, shadows: bool = True, force: bool = False) -> dict:
    """Render the (T, nq) states ``qpos_frames`` of ``task`` to ``out`` (.mp4 or .gif);
    an existing ``out`` is overwritten only with ``force``.

    Returns {'path', 'frames', 'fps', 'stride'}. Raises UserError for bad arguments.
    """
    out = Path(out)
    if out.suffix not in VIDEO_EXTENSIONS:
        raise UserError(f'--out {out}: unknown video type {out.suffix!r}, expected '
                        f'{" or ".join(VIDEO_EXTENSIONS)}')
    check_video_out(out, force)
    if width < 16 or height < 16 or width % 2 or height % 2:
        raise UserError(f'--width/--height must be even and >= 16, got {width}x{height}')
    qpos_frames = np.asarray(qpos_frames, dtype=np.float64)
    model = _rover_render_model(task)
    if qpos_frames.ndim != 2 or qpos_frames.shape[1] != model.nq or not len(qpos_frames):
        raise UserError(f'states have shape {qpos_frames.shape}, expected (T >= 1, '
                        f'{model.nq}) for task {task.name!r}')
    rate = 1.0 / task.dt_s
    fps = min(30.0, rate) if fps is None else float(fps)
    if not fps > 0:
        raise UserError(f'--fps must be > 0, got {fps}')
    stride = max(1, int(round(rate / fps)))
    model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), width)
    model.vis.global_.offheight = max(int(model.vis.global_.offheight), height)
    data = mujoco.MjData(model)
    camera = _camera(model, task.main_body)
    renderer = mujoco.Renderer(model, height, width)
    flags = renderer.scene.flags
    flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False  # nothing reflects; a costly pass
    flags[mujoco.mjtRndFlag.mjRND_SHADOW] = bool(shadows)
    writer = _VideoWriter(out, rate / stride, force)
    try:
        for qpos in qpos_frames[::stride]:
            data.qpos[:] = qpos
            data.qvel[:] = 0.0
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=camera)
            writer.append(renderer.render())
        path = writer.close()
    except BaseException:
        writer.abort()
        raise
    finally:
        renderer.close()
    return {'path': path, 'frames': writer.count, 'fps': rate / stride, 'stride': stride}


def qpos_from_bag(task, bag) -> np.ndarray:
    """The recorded states of a :class:`~lowg_rover_sim.bag.GaitBag` as (T, nq) qpos."""
    from lowg_rover_sim.rover_model import ACTUATED_JOINTS
    from lowg_rover_sim.telemetry import qpos_from_telemetry

    if tuple(bag.joint_names) != ACTUATED_JOINTS:
        raise UserError(f"{bag.path}: joint names {list(bag.joint_names)} are not the rover's "
                        f'{list(ACTUATED_JOINTS)}')
    n = min(len(bag.joint_position), len(bag.body_position))
    return np.array([qpos_from_telemetry(task.model, task.index, bag.joint_position[k],
                                         bag.body_position[k], bag.body_orientation_xyzw[k])
                     for k in range(n)])


def qpos_from_genome(genome_path, task_name: str | None, steps: int, seed: int):
    """Run a genome headless (as lowg-record does) and return (task name, (T, nq) qpos)."""
    from lowg_evolution.tools.record import gait_steps, load_genome_for_task

    record, policy, task_name = load_genome_for_task(genome_path, task_name)
    frames = [env.buffers.qpos[0].copy()
              for env, *_ in gait_steps(policy, record.genome, task_name, steps, seed)]
    return task_name, np.array(frames)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='lowg-render', description='Render a video (.mp4 or .gif) of a gait offscreen, '
        'from a genome (run headless) or from a bag written by lowg-record (replayed).')
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument('--genome', help='genome file (.npz) to run')
    source.add_argument('--bag', help='rosbag2 bag directory to replay')
    parser.add_argument('--task', choices=TASKS, default=None,
                        help="task (default: the genome's task, or the task the bag was "
                        'recorded on: a bag replays on that task only, another --task is '
                        'refused; a bag that does not record its task needs --task)')
    parser.add_argument('--out', required=True, help='video file to write (.mp4 or .gif)')
    parser.add_argument('--force', action='store_true',
                        help='overwrite an existing --out (else it is refused)')
    parser.add_argument('--width', type=int, default=640, help='pixels (default 640)')
    parser.add_argument('--height', type=int, default=480, help='pixels (default 480)')
    parser.add_argument('--fps', type=float, default=None,
                        help='frames per second (default min(30, control rate)); a frame is '
                        'taken every round(rate/fps) steps, played back in real time')
    parser.add_argument('--no-shadows', action='store_true',
                        help='skip shadows (about 2.5x faster with software OpenGL)')
    parser.add_argument('--steps', type=int, default=DEFAULT_EPISODE_STEPS,
                        help='with --genome: control steps to run at most (default '
                        '%(default)s)')
    parser.add_argument('--seed', type=int, default=0,
                        help='with --genome: episode seed (default 0)')
    return parser


def _ensure_gl(argv) -> int | None:
    """None if this process can render; else the exit status of a re-run of this command
    under the first backend that works. UserError if none does."""
    error = gl_error()
    if error is None:
        return None
    current = active_gl_backend()
    tried = [f'{current or "default"}: {error}']
    if os.environ.get(_REEXEC_FLAG):
        raise UserError(f'no offscreen OpenGL context ({tried[0]})')
    for backend in GL_BACKENDS:
        if backend == current:
            continue
        why = probe_backend(backend)
        if why is None:
            env = dict(os.environ, MUJOCO_GL=backend, PYOPENGL_PLATFORM=backend)
            env[_REEXEC_FLAG] = backend
            return subprocess.call([sys.executable, '-m', 'lowg_evolution.tools.render', *argv],
                                   env=env)
        tried.append(f'{backend}: {why}')
    raise UserError('no offscreen OpenGL backend works (' + '; '.join(tried) + '); install '
                    'EGL or OSMesa (make render-deps) and set MUJOCO_GL=egl or osmesa')


@cli_errors
def main(argv=None) -> int:
    argv = ros_args_stripped(argv)
    args = build_parser().parse_args(argv)
    if args.bag is not None:  # the bag's own task; another --task is refused
        from lowg_rover_sim.bag import replay_task

        args.task = replay_task(args.bag, args.task)
    out = Path(args.out)
    if out.suffix not in VIDEO_EXTENSIONS:
        raise UserError(f'--out {out}: unknown video type {out.suffix!r}, expected '
                        f'{" or ".join(VIDEO_EXTENSIONS)}')
    check_video_out(out, args.force)  # before any work
    rerun = _ensure_gl(argv)
    if rerun is not None:
        return rerun
    from lowg_rover_sim.tasks import make_task

    if args.bag is not None:
        from lowg_rover_sim.bag import read_gait_bag

        task = make_task(args.task)
        if not hasattr(task, 'index'):
            raise UserError(f'bags are replayed for the rover tasks only, not {args.task!r}')
        qpos = qpos_from_bag(task, read_gait_bag(args.bag))
        source = f'bag {args.bag}'
    else:
        task_name, qpos = qpos_from_genome(args.genome, args.task, args.steps, args.seed)
        task = make_task(task_name)
        source = f'genome {args.genome}'
    if not len(qpos):
        raise UserError(f'{source}: no state to render')
    done = render_qpos(task, qpos, out, width=args.width, height=args.height, fps=args.fps,
                       shadows=not args.no_shadows, force=args.force)
    print(f'rendered {done["frames"]} frames ({len(qpos)} steps, every {done["stride"]}, '
          f'{done["fps"]:g} fps, {args.width}x{args.height}, {active_gl_backend() or "gl"}) '
          f'of {task.name} from {source} -> {done["path"]}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
