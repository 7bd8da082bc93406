"""Test-wide settings: loopback-only DDS and a domain of our own, before anything imports rclpy;
and the markers of the suite, applied here by path so that the test files need not say them.

- ``ros``: starts ROS processes or imports rclpy (everything under ``test/ros/``, the
  colcon build);
- ``ray``: starts Ray (the ``test_*ray*`` files of ``test/lowg_evolution``);
- ``slow``: over about 10 s on 2 cores and neither of the above (:data:`SLOW` and the tests
  using a fixture of :data:`SLOW_FIXTURES`, measured with ``--durations``);
- ``soak``: the long soak of the ROS graph, left out of ``make test`` (setup.cfg's
  ``addopts``); ``pytest -m soak`` (or ``-m slow``) runs it.

``make test-fast`` is ``pytest -m "not ros and not ray and not slow"``; ``make test`` runs all
but the soak. Both run on two pytest-xdist workers (``-n 2 --dist loadgroup
--no-loadscope-reorder``): a test file is one unit of the schedule (its module fixtures are
built once), the Ray tests are one unit together (one local cluster at a time), the longest
units go first, and each worker has a ROS domain of its own.
A test that takes over 10 s and is neither ROS nor Ray belongs in :data:`SLOW`.
Every test fails after setup.cfg's ``timeout`` (300 s), the longest after theirs (:data:`LONG`).
"""
import os
from pathlib import Path
import signal

import pytest

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
# A suite started in the background (`make test &`) inherits an ignored SIGINT, and so would
# every process it starts: the tests of Ctrl-C need it delivered (children get the default)
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)
os.environ.setdefault('ROS_DOMAIN_ID', '42')
os.environ.setdefault('MUJOCO_GL', 'egl')

TEST_DIR = Path(__file__).resolve().parent

#: paths (relative to test/) whose tests start ROS processes or import rclpy
ROS = ('ros/', 'test_colcon_build.py')
#: paths whose tests start Ray
RAY = ('lowg_evolution/test_ray_evaluation.py', 'lowg_evolution/test_ray_faults.py',
       'lowg_evolution/test_ray_resume.py', 'lowg_evolution/test_ray_start.py',
       'lowg_evolution/test_study_ray.py')
#: paths whose tests run MuJoCo Warp: one unit of the schedule, so that one worker loads its
#: kernels (`make venv` compiled them; were Warp's kernel cache cold, one worker would
#: compile them, about 40 s on a CPU, once per session)
WARP = ('lowg_rover_sim/test_warp_physics.py', 'lowg_evolution/test_warp_runs.py')
#: the soak test (also marked ros and slow in its file) and its own, longer timeout
SOAK = ('ros/test_soak.py',)
SOAK_TIMEOUT_S = 1800
#: tests (``path``, or ``path::name`` with all its parametrizations) that take over about
#: 10 s on 2 cores and are neither ROS nor Ray (measured with --durations, 2026-12-20)
SLOW = (
    'lowg_evolution/test_run_resume.py',  # SIGKILL / SIGINT then resume: whole runs, twice
    'lowg_evolution/test_study.py::test_a_failing_run_is_reported_and_the_others_finish',
    'lowg_evolution/test_run_lock.py::test_two_processes_on_one_directory_one_runs_the_others_'
    'are_refused',
    'lowg_evolution/test_run_dir.py::test_early_stop_flags_override_the_config',
    # each parametrization a few seconds, together over 10 s
    'lowg_evolution/test_run_dir.py::test_population_fitness_holds_every_individual_of_every_'
    'generation',
    'lowg_evolution/test_evolve.py::test_every_algorithm_runs_the_protocol',
    'lowg_evolution/test_study.py::test_every_shipped_study_and_preset_validates',
    'lowg_evolution/test_evolve.py::test_resume_needs_only_the_run_directory',
    'lowg_evolution/test_evolve.py::test_sigint_stops_cleanly_with_a_checkpoint',
    'lowg_evolution/test_evaluate.py::test_a_bad_genome_file_is_one_line_and_a_non_zero_exit',
    'lowg_evolution/tools/test_bench.py::test_bench_times_the_controller_driving_the_batch',
    'lowg_evolution/tools/test_render.py::test_cli_without_mujoco_gl_finds_a_backend',
    # regenerates a committed run: 7 s of evolution and its 100-episode final test
    'lowg_evolution/test_committed_results.py::test_the_cheapest_committed_run_regenerates_bit_'
    'for_bit',
    # 100 episodes of 1000 steps on Warp's CPU device (about 20 s); whole runs on Warp
    'lowg_evolution/test_warp_runs.py',
    # the shipped calibration command on three worlds (about 15 s)
    'lowg_evolution/test_fitness_run.py::test_the_shipped_thesis_regime_meets_the_thesis_'
    'landscape_on_every_world',
)
#: module fixtures that run whole studies: every test that uses one is slow
SLOW_FIXTURES = (
    'lowg_evolution/test_study.py::finished',
    'lowg_evolution/test_study_verify.py::study',
    'lowg_evolution/test_study_damage.py::finished_pair',
)
#: a longer timeout than setup.cfg's 300 s for the longest tests (setup, call and teardown
#: together: 90-120 s each on the loaded 2-core machine, 2026-12-20), with room for a
#: machine loaded several times over
LONG = {
    'lowg_evolution/test_study_ray.py::test_ray_local_gives_the_results_of_a_run_without_ray':
        900,
    'lowg_evolution/test_ray_resume.py::test_the_driver_killed_then_resumed_on_a_fresh_ray_'
    'ends_with_the_same_best': 900,
    'lowg_evolution/test_study.py::test_run_then_report': 900,  # runs the `finished` study
    'lowg_evolution/test_study.py::test_sigkill_then_the_same_command_gives_the_same_results':
        900,
}


def _matches(relative: str, name: str, entry: str) -> bool:
    path, _, test = entry.partition('::')
    if path.endswith('/'):
        return relative.startswith(path)
    return relative == path and (not test or name == test)


@pytest.hookimpl(tryfirst=True)  # before -m deselects by these markers
def pytest_collection_modifyitems(config, items):
    used = set()
    for item in items:
        try:
            relative = Path(item.fspath).resolve().relative_to(TEST_DIR).as_posix()
        except ValueError:  # a test outside test/ (a path given on the command line)
            continue
        name = getattr(item, 'originalname', None) or item.name
        for marker, entries in (('ros', ROS), ('ray', RAY), ('slow', SLOW), ('soak', SOAK)):
            for entry in entries:
                if _matches(relative, name, entry):
                    item.add_marker(getattr(pytest.mark, marker))
                    used.add(entry)
        for entry in SLOW_FIXTURES:
            path, _, fixture = entry.partition('::')
            if relative == path and fixture in getattr(item, 'fixturenames', ()):
                item.add_marker(pytest.mark.slow)
                used.add(entry)
        if any(_matches(relative, name, entry) for entry in SOAK):
            item.add_marker(pytest.mark.timeout(SOAK_TIMEOUT_S))
        for entry, seconds in LONG.items():
            if _matches(relative, name, entry):
                item.add_marker(pytest.mark.timeout(seconds))
                used.add(entry)
    if not any('::' in str(arg) for arg in config.args):  # whole files were collected
        collected = {Path(item.fspath).resolve() for item in items}
        stale = [entry for entry in SLOW + SLOW_FIXTURES + tuple(LONG) if entry not in used
                 and (TEST_DIR / entry.partition('::')[0]).resolve() in collected]
        stale += [path for path in FILE_SECONDS if not (TEST_DIR / path).is_file()]
        if stale:
            raise pytest.UsageError(f'test/conftest.py names tests, fixtures or files that do '
                                    f'not exist (renamed?): {", ".join(stale)}')
    # a pytest-xdist worker runs with dist 'no' and its own flag loadgroup (xdist.remote.
    # setup_config); the workers' markers are the ones the schedule reads
    if getattr(config.option, 'loadgroup', False) \
            or getattr(config.option, 'dist', 'no') == 'loadgroup':
        _schedule_by_file(items)


#: seconds per file (setup + call + teardown) of the files over 8 s but the Ray ones, on two
#: workers (--durations, 2026-12-24): the schedule hands out the longest units first
FILE_SECONDS = {
    'lowg_evolution/test_study.py': 68, 'ros/test_node_processes.py': 63,
    'ros/test_controller_lifecycle.py': 43, 'lowg_evolution/test_study_damage.py': 37,
    'lowg_evolution/test_run_dir.py': 34, 'lowg_evolution/test_run_resume.py': 32,
    'ros/test_supervisor_death.py': 29, 'ros/test_controller_realtime.py': 28,
    'lowg_evolution/test_committed_results.py': 26, 'lowg_evolution/test_evolve.py': 26,
    'ros/test_signal_stops.py': 17, 'ros/test_teardown.py': 16,
    'lowg_evolution/test_study_verify.py': 12, 'ros/test_graph_evaluator.py': 12,
    'ros/test_cli_graph.py': 11, 'lowg_evolution/test_run_lock.py': 10,
    'lowg_rover_sim/test_warp_physics.py': 8, 'lowg_evolution/test_warp_runs.py': 30,
}


def _schedule_by_file(items) -> None:
    """For ``--dist loadgroup``: one group per test file, the Ray tests one group of their
    own, the Warp tests another (:data:`WARP`); the groups in the order the workers take
    them (``--no-loadscope-reorder``, as the Makefile runs it): the Ray group first (about
    190 s, the longest), then the others by :data:`FILE_SECONDS` (the Warp group by its
    files' sum), longest first, so that no long unit starts last."""
    def relative(item):
        try:
            return Path(item.fspath).resolve().relative_to(TEST_DIR).as_posix()
        except ValueError:
            return ''

    def weight(item):
        if item.get_closest_marker('ray') is not None:
            return float('inf')
        if relative(item) in WARP:
            return sum(FILE_SECONDS[path] for path in WARP)
        return FILE_SECONDS.get(relative(item), 0)

    for item in items:
        ray = item.get_closest_marker('ray') is not None
        group = 'ray' if ray else 'warp' if relative(item) in WARP else str(item.fspath)
        item.add_marker(pytest.mark.xdist_group(group))
    items.sort(key=lambda item: -weight(item))
