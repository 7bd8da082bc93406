"""``lowg-study report DIR``: DIR/report.md, DIR/results.csv, DIR/timing.csv and figures.

Everything comes from the runs' own files: final.json (the best individual's final-test
returns, one per episode), history.csv (best fitness, env steps and wall time per
generation) and population_fitness.npz (every individual's fitness per generation; row 0
the initial population). The study file's ``tables`` give the thesis' tables in their shape
with the thesis' values beside ours (:mod:`~lowg_evolution.study.tables`), its
``comparisons`` the thesis' claims, tested with Welch's t-test
(:mod:`~lowg_evolution.study.claims`, :mod:`~lowg_evolution.study.stats`).

With several seeds per configuration a table cell is the mean over seeds of each seed's
statistic, ``± the std across seeds``; the tests are run twice: on the pooled final-test
episodes (the thesis' test, n = seeds x episodes) and across seeds (one value per seed, the
mean of its final test), which also counts how much a configuration varies from run to run.

results.csv (:mod:`~lowg_evolution.study.results`) holds only what the runs compute (no
wall times): an interrupted and resumed study writes the same file, byte for byte, as an
uninterrupted one. timing.csv: :mod:`~lowg_evolution.study.timing`. Provenance (the
WARNING line under the title, the "Provenance" section, runs.json):
:mod:`~lowg_evolution.study.provenance_section`.

This module puts the sections in their order: header, claims, tables, filmstrips, seeds,
initial populations, time, runs not in the results, provenance.
"""
from datetime import datetime, timezone
import os
from pathlib import Path
import platform
import shlex

from lowg_evolution.run_files import atomic_write_text, write_json
from lowg_evolution.study import behaviour, claims, records, tables, timing
from lowg_evolution.study.markdown import one_paragraph, Page
from lowg_evolution.study.provenance_section import (
    git_commit,
    provenance_warning,
    RUNS_JSON,
    runs_json,
    write_provenance,
)
from lowg_evolution.study.results import load_runs, results_csv

COMPARABILITY = (
    "Absolute values cannot be compared with the thesis: the rover's fitness constants "
    '(speed reward, energy and impact costs, survival reward: the fitness regimes of '
    "config/worlds.yaml, each run's in its config.yaml and final.json) are ours, "
    "since the thesis does not give them, and the benchmarks are Gymnasium's v5 tasks, "
    'not the v2 ones the thesis used (they no longer install). Compare orderings and '
    'significance, not numbers.')


class Report:
    """Builds the report of the study in ``out`` (see the module docstring)."""

    def __init__(self, out: Path):
        self.out = Path(out)
        self.manifest = records.read_manifest(self.out)
        self.definition = self.manifest.get('definition') or {}
        self.runs = load_runs(self.out, self.manifest)
        self.page = Page(self.out)

    def header(self) -> None:
        """Title, WARNING line, how to regenerate, counts, machine, protocol, comparability."""
        m, page, runs = self.manifest, self.page, self.runs
        study_file = m.get('study_file', 'STUDY.yaml')
        out = shlex.quote(str(self.out))
        done = sum(r.done for r in runs)
        page.md(f'# Study `{m["study"]}`, preset `{m["preset"]}`', '')
        warning = provenance_warning(runs)
        if warning:
            page.md(f'**WARNING: {warning}**', '')
        if self.definition.get('title'):
            page.md(str(self.definition['title']), '')
        page.md('Regenerate (runs that are done are kept; the report is rebuilt from them):',
                '', '```', f'lowg-study run {shlex.quote(study_file)} --preset '
                f'{m["preset"]} --out {out} && lowg-study report {out}', '```', '',
                f'- runs: {len(runs)} ({done} done, '
                f'{sum(r.state == "failed" for r in runs)} failed, '
                + (f'{sum(r.state == "damaged" for r in runs)} damaged, '
                   if any(r.state == 'damaged' for r in runs) else '')
                + f'{sum(r.state == "pending" for r in runs)} not finished)',
                f'- commit: {git_commit()}',
                f'- machine: {platform.platform()}, {platform.machine()}, '
                f'{os.cpu_count()} CPUs ({platform.processor() or "unknown processor"})',
                f'- date: {datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")}', '')
        if runs:
            c = runs[0].spec.config
            page.md(f'Protocol: population {c["population"]}, {c["episodes"]} episode(s) per '
                    f'new individual, re-test of the population on {c["retest_episodes"]} '
                    f'episodes every {c["epoch"]} generations, {c["generations"]} generations'
                    f'{" (early stop)" if c["early_stop"] else ""}, final test of the best '
                    f'on {c["final_episodes"]} episodes; seeds '
                    f'{sorted({r.spec.seed for r in runs})}.', '')
        if self.definition.get('description'):
            page.md(one_paragraph(self.definition['description']), '')
        page.md(f'**Comparability.** {COMPARABILITY}', '')

    def failures(self) -> None:
        """The runs that failed, are damaged or have not finished."""
        failed = [r for r in self.runs if r.state in ('failed', 'damaged')]
        pending = [r for r in self.runs if r.state == 'pending']
        if not failed and not pending:
            return
        self.page.md('## Runs not in the results', '')
        for run in failed:
            self.page.md(f'- {run.spec.name}: ' + ('' if run.state == 'damaged' else 'failed: ')
                         + run.error)
        for run in pending:
            self.page.md(f'- {run.spec.name}: not finished')
        self.page.md('')

    def write(self) -> Path:
        page, runs = self.page, self.runs
        self.header()
        claims.write_verdicts(page, runs, self.definition.get('comparisons') or [])
        tables.write_tables(page, runs, self.definition.get('tables') or [])
        behaviour.write_filmstrips(page, runs)
        tables.write_seeds(page, runs)
        tables.write_initial_populations(page, runs)
        timing_rows = timing.write_timing(page, runs, self.definition.get('thesis_timing'))
        self.failures()
        write_provenance(page, runs)
        atomic_write_text(self.out / 'results.csv', results_csv(runs))
        write_json(self.out / RUNS_JSON, runs_json(self.manifest, runs))
        atomic_write_text(self.out / 'timing.csv', timing.timing_csv(timing_rows))
        page.md('Files: results.csv (one row per run: the final test), timing.csv (time per '
                'run), runs.json (what regenerates each run: `lowg-study verify`) and the '
                'figures above, beside this report.', '')
        atomic_write_text(self.out / 'report.md', page.text())
        return self.out / 'report.md'


def write_report(out: Path) -> Path:
    """Write DIR/report.md, results.csv, timing.csv and the figures; return report.md."""
    return Report(out).write()
