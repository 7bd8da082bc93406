"""``python -m lowg_evolution.tools.graph_bench``: the lockstep throughput figure of
benchmarks/README.md, measured through real node processes."""
import json

import pytest

from lowg_evolution.tools.graph_bench import main

pytestmark = pytest.mark.ros


def test_it_measures_the_steps_it_ran(capsys):
    assert main(['--steps', '30', '--episodes', '2', '--json']) == 0
    figures = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert (figures['graphs'], figures['episodes']) == (1, 2)
    assert 2 <= figures['env_steps'] <= 60  # two episodes of at most 30 steps
    assert figures['steps_per_s'] == pytest.approx(figures['env_steps'] / figures['seconds'])


def test_bad_arguments_are_one_line_before_any_node_starts(capsys):
    assert main(['--episodes', '0']) == 2
    err = capsys.readouterr().err
    assert '--episodes' in err and 'Traceback' not in err
