"""lowg-bench reports its figures as one JSON line (the numbers are for humans, not asserted)."""
import json

import numpy as np
import pytest

from lowg_evolution.tools.bench import main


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


def test_bench_times_the_controller_driving_the_batch(capsys):
    assert main(['--task', 'moon', '--envs', '200', '--steps', '3', '--rounds', '1',
                 '--controller', 'snn', '--json', '--no-compare']) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert result['controller'] == 'snn' and result['controller_dtype'] == 'float32'
    for key in ('controller_step_s', 'physics_control_step_s', 'controller_step_hot_s',
                'one_thread_physics_control_step_s', 'open_loop_physics_control_step_s'):
        assert result[key] > 0, key
    assert result['controller_to_physics'] == round(
        result['controller_step_s'] / result['physics_control_step_s'], 4)
    assert result['controller_to_physics_rounds'] == [result['controller_to_physics']]
    assert main(['--task', 'moon', '--envs', '100', '--steps', '2', '--rounds', '1',
                 '--controller', 'snn', '--controller-dtype', 'float64', '--json',
                 '--no-compare']) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert result['controller_dtype'] == 'float64'


def test_closed_loop_round_gives_both_envs_the_same_episodes():
    """The one-thread env takes the threaded env's actions and so runs the same episodes
    (the physics is bit-identical across thread counts): its step is the same physics."""
    from lowg_evolution.tools.policy_timing import closed_loop_round
    from lowg_rover_sim import make_vec
    from lowg_snn_controller import make_policy

    multi = make_vec('moon', 20, num_threads=2, autoreset=True)
    single = make_vec('moon', 20, num_threads=1, autoreset=True)
    policy = make_policy('snn', multi.task.obs_dim, multi.task.act_dim)
    timing = closed_loop_round(multi, single, policy, steps=5, seed=3, individuals=10)
    assert timing.policy_step_s > 0 and timing.physics_step_s > 0
    action = np.zeros((20, multi.task.act_dim))
    np.testing.assert_array_equal(multi.step(action)[0], single.step(action)[0])
    with pytest.raises(ValueError, match='do not split into 3 individuals'):
        closed_loop_round(multi, single, policy, steps=2, individuals=3)
    multi.close()
    single.close()


def test_time_policy_step_gives_the_median_wall_time_of_a_step():
    from lowg_evolution.tools.policy_timing import time_policy_step
    from lowg_snn_controller import make_policy

    seconds = time_policy_step(make_policy('snn', 6, 2), 3, 2, steps=5)
    assert 0.0 < seconds < 1.0
