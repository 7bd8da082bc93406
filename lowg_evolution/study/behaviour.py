"""What the evolved rovers did: the report's behaviour tables and gait filmstrips.

A return says how well a rover scored, not what it did (thesis 3.2, 5.3.1, Appendix B:
"a good result in the numbers is not necessarily connected to a desired behaviour"). From
each run's final test (``final.json``'s ``gait``: per episode, :mod:`lowg_rover_sim.gait`)
the report shows, per configuration (the runs that differ only in their seed), the median
forward speed (m/s and body lengths/s), distance, cost of transport (over the episodes
where it is defined), the fall rate and the verdicts of all its final-test episodes, and a
filmstrip of the best run's first final-test episode (:mod:`lowg_evolution.tools.filmstrip`).
Runs without gait metrics (made before they existed, or a Gymnasium benchmark) show n/a.
"""
import os
from pathlib import Path
import subprocess
import sys

import numpy as np

from lowg_evolution.study.markdown import slug
from lowg_rover_sim.gait import VERDICTS

#: the longest a filmstrip may take (its episode and six frames: seconds, on a loaded machine)
FILMSTRIP_TIMEOUT_S = 600
#: the offscreen GL backends a filmstrip renders with in the report's own process
OFFSCREEN_GL = ('egl', 'osmesa')
GAIT_COLUMNS = ('fitness', 'speed_mps', 'distance_m', 'cost_of_transport', 'fall_rate',
                *VERDICTS)
"""results.csv's columns from the run's final-test gait (its summary) and its fitness
regime."""


def gait_summary(run) -> dict | None:
    final = run.final if run.done else None
    gait = (final or {}).get('gait')
    return gait.get('summary') if isinstance(gait, dict) else None


def gait_row(run) -> dict:
    """The GAIT_COLUMNS of ``run``'s results.csv row ('' where undefined)."""
    summary = gait_summary(run)
    row = {'fitness': run.spec.config.get('fitness', 'default')}
    if summary is None:
        return {**row, **{k: '' for k in GAIT_COLUMNS[1:]}}
    for name in ('speed_mps', 'distance_m', 'cost_of_transport'):
        value = summary.get(name)
        row[name] = repr(value['median']) if value else ''
    row['fall_rate'] = repr(summary['fall_rate']) if summary['fall_rate'] is not None else ''
    row.update({v: summary['verdicts'][v] for v in VERDICTS})
    return row


def _episodes(runs) -> list[dict]:
    out = []
    for run in runs:
        gait = (run.final or {}).get('gait') if run.done else None
        if isinstance(gait, dict):
            out.extend(gait.get('episodes') or [])
    return out


def _median(episodes, name, fmt) -> str:
    values = [e[name] for e in episodes if e.get(name) is not None]
    return format(float(np.median(values)), fmt) if values else 'n/a'


def behaviour_rows(configurations: dict) -> list[list[str]]:
    """One row per configuration (name -> its runs): runs, median speed, body lengths/s,
    distance, cost of transport, fall rate, verdict counts over all final-test episodes."""
    rows = []
    for name, runs in configurations.items():
        episodes = _episodes(runs)
        done = [r for r in runs if r.done]
        if not episodes:
            rows.append([name, str(len(done)), *['n/a'] * 6])
            continue
        counts = {v: sum(e['verdict'] == v for e in episodes) for v in VERDICTS}
        verdicts = ', '.join(f'{v} {c}' for v, c in counts.items() if c)
        rows.append([name, str(len(done)), _median(episodes, 'speed_mps', '.3f'),
                     _median(episodes, 'speed_body_lengths_ps', '.3f'),
                     _median(episodes, 'distance_m', '.2f'),
                     _median(episodes, 'cost_of_transport', '.2f'),
                     f'{counts["falls"] / len(episodes):.0%}', verdicts])
    return rows


BEHAVIOUR_HEADER = ['configuration', 'runs', 'speed (m/s)', 'body lengths/s', 'distance (m)',
                    'cost of transport', 'fall rate', 'verdicts (final-test episodes)']


def best_run(runs):
    """The run of a configuration with the highest final-test median (None if none)."""
    done = [r for r in runs if r.done and r.returns is not None and gait_summary(r)]
    return max(done, key=lambda r: float(np.median(r.returns))) if done else None


def filmstrip(run, out: Path) -> str | None:
    """Render ``run``'s best genome on its first final-test episode to ``out`` (PNG);
    None when done, else why it could not be made (no display driver, a benchmark).

    With ``MUJOCO_GL`` egl or osmesa it renders here; otherwise (unset: GLFW, which aborts
    the process without a display) in a child process with egl, so that a GL driver that
    aborts costs the report one picture, not the report."""
    if os.environ.get('MUJOCO_GL') in OFFSCREEN_GL:
        from lowg_evolution.tools.filmstrip import filmstrip_of_run

        try:
            filmstrip_of_run(run.directory, out)
        except Exception as error:  # noqa: BLE001 - a missing GL driver must not stop a report
            text = str(error).splitlines()[0] if str(error) else ''
            return f'{type(error).__name__}: {text}'
        return None
    env = dict(os.environ, MUJOCO_GL='egl', PYOPENGL_PLATFORM='egl')
    try:
        done = subprocess.run([sys.executable, '-m', 'lowg_evolution.tools.filmstrip',
                               str(run.directory), str(out)], env=env, capture_output=True,
                              text=True, timeout=FILMSTRIP_TIMEOUT_S, stdin=subprocess.DEVNULL)
    except (OSError, subprocess.TimeoutExpired) as error:
        return f'{type(error).__name__}: {error}'
    if done.returncode == 0:
        return None
    lines = [line.strip() for line in done.stderr.splitlines() if line.strip()]
    return lines[-1] if lines else f'exit status {done.returncode}'


def write_filmstrips(page, runs: list) -> None:
    """The report's "What the best rovers do": per configuration, the best run's first
    final-test episode in six frames (``page``: a :class:`~lowg_evolution.study.markdown.
    Page`)."""
    groups = {}
    for run in runs:
        groups.setdefault(run.spec.configuration, []).append(run)
    rows = []
    for name, group in groups.items():
        best = best_run(group)
        if best is None:
            continue
        film = f'filmstrip_{slug(name)}.png'
        why = filmstrip(best, page.out / film)
        first = (best.final.get('gait') or {}).get('episodes', [{}])[0]
        what = (f'{first.get("verdict", "?")}, {first.get("distance_m", 0.0):.2f} m in '
                f'{first.get("steps", 0)} steps')
        if why is None:
            page.figures.append(film)
            rows.append([name, best.spec.name, what, f'![{name}]({film})'])
        else:
            rows.append([name, best.spec.name, what, f'not rendered ({why})'])
    if rows:
        page.md('## What the best rovers do', '',
                'Per configuration, the run with the best final-test median, on its first '
                'final-test episode: six frames from the first control step to the last '
                '(python -m lowg_evolution.tools.filmstrip RUN_DIR OUT.png).', '')
        page.table(['configuration', 'best run', 'first final-test episode', 'gait'], rows)
