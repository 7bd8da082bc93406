"""lowg-bench reports its figures as one JSON line (the numbers are for humans, not asserted)."""
import json

from lowg_rover_sim.bench import main


def test_bench_ends_with_the_json_figures(capsys):
    assert main(['--task', 'moon', '--envs', '8', '--threads', '2', '--steps', '4', '--json',
                 '--no-compare']) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    for key in ('env_steps_per_s', 'physics_limit_steps_per_s', 'ratio_to_physics_limit',
                'threads', 'mj_steps_per_control_step', 'physics_calls_ratio_to_physics_limit',
                'outside_physics_share'):
        assert key in result
    assert result['threads'] == 2 and result['mj_steps_per_control_step'] == 2
    assert result['env_steps_per_s'] > 0 and result['ratio_to_physics_limit'] > 0
    assert 0 < result['outside_physics_share'] < 1
    assert result['physics_calls_ratio_to_physics_limit'] > result['ratio_to_physics_limit']


def test_bench_refuses_bad_arguments_in_one_line(capsys):
    assert main(['--envs', '0']) == 2
    err = capsys.readouterr().err.strip()
    assert 'error' in err and len(err.splitlines()) == 1
