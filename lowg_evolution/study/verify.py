"""``lowg-study verify REPORT_DIR``: regenerate runs of a report and compare them, bit for bit.

``REPORT_DIR`` is a study directory or a published copy of its report (``docs/results/*``):
it must hold ``runs.json`` and ``results.csv`` as ``lowg-study report`` writes them. Each
selected run (``--run NAME``, repeatable; ``--sample K`` of the finished runs drawn with
``--seed``; or ``--all``) is evolved again from its recorded config.yaml by the ordinary
lowg-evolve (in this process, as the study worker runs it) in a temporary directory
(``--keep DIR`` keeps it), and its results.csv row is rebuilt by the report's own code.
Every column that comes from the run is compared with the committed row as text (floats are
written as their exact repr), and the run's best fitness per generation and final-test
returns with those in runs.json.

stdout gets per run ``NAME: OK`` or ``NAME: DIFFERS`` with a line per difference (column,
committed value, regenerated value), and a note when this checkout's commit is not the
run's recorded one or has uncommitted changes (then a difference may come from the code,
not the run). Progress goes to stderr. Exit status 0 when every verified run matches, 1
when one differs or cannot be regenerated, 2 on a user error (no runs.json: the report
predates provenance and must be regenerated; an unknown or unfinished run).
"""
import contextlib
import csv
import json
from pathlib import Path
import random
import sys
import tempfile

from lowg_evolution import provenance
from lowg_evolution.run_files import write_config
from lowg_evolution.study.provenance_section import RUNS_JSON
from lowg_evolution.study.results import NOT_FROM_THE_RUN, result_row, Run
from lowg_evolution.study.spec import RunSpec
from lowg_rover_sim.base.cli import UserError


def load_report(report_dir: Path) -> tuple[dict, dict]:
    """runs.json and results.csv of ``report_dir`` (rows by run name); UserError if absent."""
    report_dir = Path(report_dir)
    if not report_dir.is_dir():
        raise UserError(f'{report_dir} is not a directory (expected a study or report '
                        'directory holding runs.json and results.csv)')
    runs_path, results_path = report_dir / RUNS_JSON, report_dir / 'results.csv'
    if not runs_path.is_file():
        what = 'report' if results_path.is_file() else 'directory'
        raise UserError(f'{report_dir} holds no {RUNS_JSON}: the {what} predates provenance '
                        'and cannot be verified; regenerate its runs and report with '
                        "today's lowg-study (the command at the top of its report.md)")
    if not results_path.is_file():
        raise UserError(f'{report_dir} holds {RUNS_JSON} but no results.csv')
    try:
        with open(runs_path, encoding='utf-8') as stream:
            runs = json.load(stream)
        if not isinstance(runs, dict) or not isinstance(runs.get('runs'), list):
            raise ValueError('not a mapping with a list of runs')
    except (OSError, UnicodeDecodeError, ValueError) as error:
        raise UserError(f'{runs_path} is damaged: {error}') from None
    try:
        with open(results_path, encoding='utf-8', newline='') as stream:
            rows = {row['run']: row for row in csv.DictReader(stream)}
    except (OSError, UnicodeDecodeError, csv.Error, KeyError) as error:
        raise UserError(f'{results_path} is not a results.csv of lowg-study report '
                        f'({error})') from None
    return runs, rows


def select(entries: list[dict], rows: dict, names=None, sample: int | None = None,
           seed: int = 0, every: bool = False) -> list[dict]:
    """The runs to verify, in the report's order; UserError for an unknown or unfinished
    run."""
    by_name = {e.get('name'): e for e in entries}
    finished = [e for e in entries if e.get('state') == 'done' and e.get('config')
                and e.get('name') in rows]
    if names:
        chosen = []
        for name in dict.fromkeys(names):
            if name not in by_name:
                known = ', '.join(str(e.get('name')) for e in entries[:6])
                raise UserError(f'no run {name!r} in the report (runs: {known}'
                                f'{" ..." if len(entries) > 6 else ""})')
            if by_name[name] not in finished:
                raise UserError(f'run {name!r} is not finished in the report (state '
                                f'{by_name[name].get("state")}): nothing to verify')
            chosen.append(by_name[name])
        return [e for e in entries if e in chosen]
    if not finished:
        raise UserError('the report has no finished run to verify')
    if every:
        return finished
    if sample is None or sample < 1:
        raise UserError(f'--sample must be at least 1, got {sample}')
    picked = random.Random(seed).sample(range(len(finished)), min(sample, len(finished)))
    return [finished[i] for i in sorted(picked)]


def spec_of(entry: dict) -> RunSpec:
    """The RunSpec of a runs.json entry (its config without threads, as the study's)."""
    labels = entry.get('labels') or {}
    config = {k: v for k, v in entry['config'].items() if k != 'threads'}
    return RunSpec(entry['name'], labels.get('task', config.get('task')),
                   labels.get('arch', config.get('arch')),
                   labels.get('algo', config.get('algo')),
                   labels.get('seed', config.get('seed')),
                   tuple((k, v) for k, v in entry.get('point') or []), config)


def regenerate(entry: dict, work: Path, threads: int | None, progress: bool):
    """Evolve the run of ``entry`` again under ``work``; (exit status, report Run)."""
    from lowg_evolution.evolve_cli import main as evolve_main

    spec = spec_of(entry)
    config_path = Path(work) / 'configs' / f'{spec.name}.yaml'
    config_path.parent.mkdir(parents=True, exist_ok=True)
    write_config(config_path, spec.config)
    directory = Path(work) / 'runs' / spec.name
    arguments = ['--config', str(config_path), '--out', str(directory), '--force']
    if threads is not None:
        arguments += ['--threads', str(threads)]
    if not progress:
        arguments.append('--no-progress')
    with contextlib.redirect_stdout(sys.stderr):  # lowg-evolve's summary is progress here
        try:
            code = evolve_main(arguments)
        except SystemExit as exit_:  # argparse
            code = exit_.code if isinstance(exit_.code, int) else 2
    return int(code or 0), Run(Path(work), spec, {})


def _first_difference(committed, regenerated, what: str) -> str | None:
    committed, regenerated = list(committed), list(regenerated)
    for i, (a, b) in enumerate(zip(committed, regenerated)):
        if repr(float(a)) != repr(float(b)):
            return f'{what}: first differs at {i} (committed {a!r}, regenerated {b!r})'
    if len(committed) != len(regenerated):
        return f'{what}: committed {len(committed)} values, regenerated {len(regenerated)}'
    return None


def differences(entry: dict, committed: dict, run: Run) -> list[str]:
    """What differs between the committed row (and runs.json entry) and ``run``."""
    if not run.done:
        return ['the regenerated run did not finish']
    regenerated = {k: '' if v is None else str(v) for k, v in result_row(run).items()}
    found = []
    for column, value in committed.items():
        if column in NOT_FROM_THE_RUN or column is None:
            continue
        if column not in regenerated:
            continue  # a column today's report no longer writes: listed by verify()
        if value != regenerated[column]:
            found.append(f'{column}: committed {value}, regenerated {regenerated[column]}')
    if entry.get('history_best') is not None:
        text = _first_difference(entry['history_best'], [h['best'] for h in run.history],
                                 'best fitness per generation (history.csv)')
        if text:
            found.append(text)
    if entry.get('final_returns') is not None:
        text = _first_difference(entry['final_returns'], run.returns.tolist(),
                                 'final-test returns (episode)')
        if text:
            found.append(text)
    return found


def _source_note(entry: dict, here: dict) -> str | None:
    recorded = entry.get('provenance')
    if recorded is None:
        return ('the run has no provenance (made before it was recorded): the commit that '
                'produced it is unknown')
    notes = []
    if not recorded.get('consistent', False):
        notes.append('its record is not consistent (' + ', '.join(
            recorded.get('problems') or ['unknown']) + ')')
    if recorded.get('commit') != here['commit']:
        notes.append(f'it was made at commit {recorded.get("commit")}, this checkout is at '
                     f'{here["commit"]}')
    if here['dirty'] is not False:
        notes.append('this checkout has uncommitted changes')
    return '; '.join(notes) or None


def verify(report_dir: Path, *, names=None, sample: int | None = None, seed: int = 0,
           every: bool = False, threads: int | None = None, keep: Path | None = None,
           progress: bool | None = None) -> int:
    """Verify the selected runs of ``report_dir`` (module docstring); the exit status."""
    runs, rows = load_report(report_dir)
    chosen = select(runs['runs'], rows, names, sample, seed, every)
    progress = sys.stderr.isatty() if progress is None else progress
    here = provenance.git_state()
    failed = 0
    with contextlib.ExitStack() as stack:
        if keep is None:
            work = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix='lowg-verify-')))
        else:
            work = Path(keep)
            work.mkdir(parents=True, exist_ok=True)
        for i, entry in enumerate(chosen):
            name = entry['name']
            print(f'[{i + 1}/{len(chosen)}] regenerating {name} ...', file=sys.stderr,
                  flush=True)
            code, run = regenerate(entry, work, threads, progress)
            note = _source_note(entry, here)
            if code != 0:
                found = [f'lowg-evolve exited with status {code} (its error is above)']
            else:
                found = differences(entry, rows[name], run)
            print(f'{name}: {"DIFFERS" if found else "OK"}')
            for line in found:
                print(f'  {line}')
            unchecked = [c for c in rows[name] if c not in NOT_FROM_THE_RUN
                         and c is not None and c not in result_row(run)]
            if unchecked:
                print(f'  not checked (not written by this report version): '
                      f'{", ".join(unchecked)}')
            if note:
                print(f'  note: {note}')
            failed += bool(found)
    print(f'verified {len(chosen)} run(s): {len(chosen) - failed} OK, {failed} differ')
    return 1 if failed else 0
