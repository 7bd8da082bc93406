"""The committed study reports regenerate: provenance recorded, one clean commit per study,
and one run of the cheapest report regenerated bit for bit on every CI run."""
import csv
import json
import os
from pathlib import Path
import subprocess
import sys

import pytest

REPO = Path(__file__).resolve().parents[2]
RESULTS = REPO / 'docs' / 'results'
REPORTS = sorted(p for p in RESULTS.iterdir() if (p / 'report.md').is_file())
#: the SNN under the `thesis` regime's constants for the Moon, with a 20-step spike train and
#: weights at 3 times the initial scale: about 7 s of evolution, then 100 episodes
CHEAPEST = ('snn_ablation-quick',
            'moon-snn-de-spike_train_length20-input_mappingdense-weight_init_scale3.0-s0')
#: reports made before runs recorded their provenance, not yet regenerated (issue 22 stays
#: open until this is empty): their rows come from no known commit
NOT_YET_REGENERATED = set()


@pytest.mark.parametrize('report', REPORTS, ids=[p.name for p in REPORTS])
def test_a_committed_report_comes_from_one_clean_commit(report):
    if report.name in NOT_YET_REGENERATED:
        assert not (report / 'runs.json').exists()  # regenerated: take it off the list
        pytest.skip(f'{report.name}: made before provenance, not yet regenerated')
    runs = json.loads((report / 'runs.json').read_text())['runs']
    assert runs, report
    commits = {r['provenance']['commit'] for r in runs if r.get('provenance')}
    assert len(commits) == 1 and all(r.get('provenance') for r in runs), commits
    assert not any(r['provenance']['dirty'] for r in runs)
    assert 'WARNING' not in (report / 'report.md').read_text().split('\n## ')[0]
    rows = list(csv.DictReader(open(report / 'results.csv')))
    assert {r['commit'] for r in rows} == commits and {r['dirty'] for r in rows} == {'false'}


def test_the_cheapest_committed_run_regenerates_bit_for_bit(tmp_path):
    report, run = CHEAPEST
    env = {**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    done = subprocess.run([sys.executable, '-m', 'lowg_evolution.study.cli', 'verify',
                           str(RESULTS / report), '--run', run, '--no-progress',
                           '--keep', str(tmp_path / 'regenerated')],
                          capture_output=True, text=True, env=env, timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr
    assert f'{run}: OK' in done.stdout
