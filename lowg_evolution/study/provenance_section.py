"""What produced a study's runs: the report's WARNING line, its "Provenance" section and
runs.json.

The "Provenance" section counts the runs per (commit, dirty, environment), from each run's
provenance.json (:mod:`lowg_evolution.provenance`); :func:`provenance_warning` is the
WARNING line under the report's title when the finished runs came from more than one
commit or environment, from a tree with uncommitted changes, or have no provenance.json
(made before it existed). ``runs.json`` holds per run its name, labels, state,
config.yaml, provenance.json, best fitness per generation and final-test returns: what
``lowg-study verify`` (:mod:`lowg_evolution.study.verify`) regenerates and compares.
"""
from pathlib import Path
import subprocess

from lowg_evolution import provenance as provenance_info
from lowg_evolution.study.markdown import Page

RUNS_JSON = 'runs.json'
RUNS_JSON_VERSION = 1


def git_commit() -> str:
    """The commit of this checkout (the report's tool), with a note when it is dirty."""
    root = Path(__file__).resolve().parents[2]
    try:
        head = subprocess.run(['git', 'rev-parse', 'HEAD'], cwd=root, capture_output=True,
                              text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(['git', 'status', '--porcelain', '--untracked-files=no'],
                               cwd=root, capture_output=True, text=True, timeout=10).stdout
    except (OSError, subprocess.SubprocessError):
        return 'unknown (no git)'
    if not head:
        return 'unknown (not a git checkout)'
    return head + (' (with uncommitted changes in the tree)' if dirty.strip() else '')


def provenance_problems(runs: list) -> list[str]:
    """Why the finished runs do not come from one clean commit and environment."""
    done = [r for r in runs if r.done]
    known = [r for r in done if r.provenance is not None]
    problems = []
    missing = len(done) - len(known)
    if missing:
        problems.append(f'{missing} of {len(done)} finished run(s) have no provenance.json '
                        '(made before provenance was recorded: what produced them is '
                        'unknown)')
    dirty = sum(r.provenance['dirty'] is not False for r in known)
    if dirty:
        problems.append(f'{dirty} run(s) came from a tree with uncommitted changes '
                        '(or not from a git checkout)')
    commits = {c for r in known for c in str(r.provenance['commit']).split('+')}
    if len(commits) > 1:
        problems.append(f'the runs come from {len(commits)} commits')
    environments = {r.environment for r in known}
    if len(environments) > 1 or any(e.startswith('mixed') for e in environments):
        problems.append(f'the runs come from {len(environments)} environments '
                        '(Python and package versions)')
    return problems


def provenance_warning(runs: list) -> str:
    """The WARNING line's text ('' when the runs come from one clean commit)."""
    problems = provenance_problems(runs)
    if not problems:
        return ''
    return ('these results may not regenerate from one commit: ' + '; '.join(problems)
            + '. A committed report must come from one clean commit (see Provenance).')


def write_provenance(page: Page, runs: list) -> None:
    """The commits, dirty flags and environments of the runs, with run counts."""
    page.md('## Provenance', '', 'What produced each run (its provenance.json: commit, '
            'uncommitted changes, Python and package versions, machine). `lowg-study '
            'verify` regenerates runs from runs.json and compares them with '
            'results.csv, bit for bit.', '')
    started = [r for r in runs if r.done or r.provenance is not None]
    environments = list(dict.fromkeys(r.environment for r in started if r.provenance))
    combinations = {}
    for run in started:
        if run.provenance is None:
            key = ('none (no provenance.json)', 'unknown', '')
        else:
            p = run.provenance
            dirty = {True: 'yes', False: 'no'}.get(p['dirty'], 'unknown')
            others = [t for t in p['problems'] if 'uncommitted' not in t]
            if others:  # resumed at another commit or environment, say
                dirty += ' (' + ', '.join(others) + ')'
            key = (f'`{p["commit"]}`', dirty, f'E{environments.index(run.environment) + 1}')
        combinations.setdefault(key, []).append(run)
    page.table(['commit', 'uncommitted changes', 'environment', 'runs'],
               [[*key, str(len(group))] for key, group in combinations.items()])
    for i, text in enumerate(environments):
        page.md(f'- E{i + 1}: {text}')
    machines = {}
    for run in started:
        for session in (run.provenance or {}).get('sessions', []):
            m = session.get('machine') or {}
            name = f'{m.get("hostname")} ({m.get("processor")}, {m.get("cpus")} CPUs)'
            machines.setdefault(name, set()).add(run.spec.name)
    if machines:
        page.md('- machines: ' + '; '.join(f'{k}: {len(v)} run(s)'
                                          for k, v in machines.items()))
    page.md(f'- this report: {git_commit()}', '')


def runs_json(manifest: dict, runs: list) -> dict:
    """runs.json: per run what regenerates it and what it gave (see the module doc)."""
    tool = provenance_info.git_state()
    return {'version': RUNS_JSON_VERSION, 'study': manifest.get('study'),
            'preset': manifest.get('preset'),
            'report_commit': tool['commit'], 'report_dirty': tool['dirty'],
            'runs': [{'name': r.spec.name, 'labels': r.labels,
                      'point': [list(p) for p in r.spec.point], 'state': r.state,
                      'config': r.config_file if r.done else None,
                      'provenance': r.provenance,
                      'history_best': [h['best'] for h in r.history] if r.done else None,
                      'final_returns': r.returns.tolist() if r.returns is not None
                      else None}
                     for r in runs]}
