"""The sim node's episode logic without ROS: lockstep waits for each step's command, late
answers are dropped, pause and step budgets, resets, and the real-time watchdog."""
import numpy as np
import pytest

from lowg_rover_sim import make_vec
from lowg_rover_sim.sim_loop import EpisodeResult, Publish, SimLoop, stamp_label

TASK = 'moon'
SEED = 7
STATE = Publish(state=True)
NOTHING = Publish()


@pytest.fixture(scope='module')
def env():
    env = make_vec(TASK, 1, num_threads=1, autoreset=False, reset_noise_scale=0.0)
    yield env
    env.close()


@pytest.fixture(scope='module')
def ref_env():
    """A second env of the same task: the references, stepped directly."""
    env = make_vec(TASK, 1, num_threads=1, autoreset=False, reset_noise_scale=0.0)
    yield env
    env.close()


@pytest.fixture(scope='module')
def dt_ns(env):
    return int(round(env.task.dt_s * 1e9))


def efforts(k: int) -> np.ndarray:
    """A distinct, bounded command for step ``k`` (N m)."""
    return np.sin(np.arange(13) + k) * 5.0


def reference(ref_env, commands):
    """The state (qpos, qvel) and summed reward after ``commands`` from seed SEED, stepped
    directly on ``ref_env``."""
    ref_env.reset(seed=[SEED])
    total = 0.0
    for command in commands:
        _, reward, *_ = ref_env.step_efforts(command[None, :])
        total += float(reward[0])
    return state_of(ref_env), total


def state_of(env) -> np.ndarray:
    return np.concatenate([env.buffers.qpos[0], env.buffers.qvel[0]])


def lockstep(env, **settings) -> SimLoop:
    return SimLoop(env, 'lockstep', episode_seed=SEED, **settings)


def test_lockstep_steps_once_per_command_and_with_that_command(env, ref_env, dt_ns):
    loop = lockstep(env)
    assert loop.start() == STATE and loop.observation_ns == 0 and loop.awaiting_command
    for now in range(1, 4):  # ticks without a command never step
        assert loop.tick(now * 10**9) == NOTHING
    assert loop.observation_ns == 0
    for k in range(5):
        assert loop.command(efforts(k), loop.observation_stamp) == STATE
        assert loop.observation_ns == (k + 1) * dt_ns
        np.testing.assert_array_equal(loop.efforts, efforts(k))
    expected, _ = reference(ref_env, [efforts(k) for k in range(5)])
    np.testing.assert_array_equal(state_of(env), expected)
    assert loop.ignored_commands == 0


def test_lockstep_drops_a_late_answer(env, dt_ns):
    loop = lockstep(env)
    loop.start()
    first = loop.observation_stamp
    assert loop.command(efforts(0), first) == STATE
    # a second answer to the first observation (e.g. from a stale controller) is dropped
    assert loop.command(efforts(1), first) == NOTHING
    assert loop.ignored_commands == 1 and loop.observation_ns == dt_ns
    assert loop.awaiting_command
    # an unstamped command answers the current observation
    assert loop.command(efforts(1)) == STATE and loop.observation_ns == 2 * dt_ns


def test_lockstep_waits_for_listeners(env):
    listening = []
    loop = SimLoop(env, 'lockstep', listening=lambda: bool(listening), episode_seed=SEED)
    assert loop.start() == NOTHING and not loop.awaiting_command
    assert loop.command(efforts(0)) == NOTHING and loop.ignored_commands == 1
    assert loop.tick(0) == NOTHING
    listening.append(True)
    assert loop.tick(0) == STATE and loop.observation_ns == 0 and loop.awaiting_command


def test_episode_end_gives_the_result_and_waits_for_a_reset(env, ref_env):
    loop = lockstep(env, max_steps=4)
    loop.start()
    commands = [efforts(k) for k in range(4)]
    outs = [loop.command(c) for c in commands]
    assert outs[:3] == [STATE] * 3
    assert outs[3].state and isinstance(outs[3].result, EpisodeResult)
    _, total = reference(ref_env, commands)
    assert outs[3].result == EpisodeResult(total, 4, False, SEED, 1)
    assert outs[3].result.as_list() == [total, 4.0, 0.0, float(SEED), 1.0]
    assert not loop.running and not loop.awaiting_command
    assert loop.command(efforts(4)) == NOTHING and loop.ignored_commands == 1
    assert loop.tick(10**12) == NOTHING  # lockstep: no reset of its own
    loop.episode_seed = SEED + 1
    assert loop.reset() == STATE
    assert (loop.episode_id, loop.observation_ns) == (2, 0) and loop.running


def test_reset_in_flight_drops_the_old_episodes_command(env, ref_env, dt_ns):
    loop = lockstep(env, command_timeout_s=0.5)
    loop.start()
    loop.command(efforts(0))
    assert loop.reset(now_ns=0) == NOTHING  # the answer to step 1 may be on its way
    assert not loop.running and loop.requested_episode_id == 2
    # that answer arrives: dropped, and the new episode starts from its first state
    assert loop.command(efforts(1), stamp_label(dt_ns)) == STATE
    assert loop.ignored_commands == 1 and loop.episode_id == 2
    assert loop.observation_ns == 0
    np.testing.assert_array_equal(loop.efforts, np.zeros(13))
    np.testing.assert_array_equal(state_of(env), reference(ref_env, [])[0])
    loop.command(efforts(2))
    np.testing.assert_array_equal(state_of(env), reference(ref_env, [efforts(2)])[0])


def test_reset_in_flight_gives_up_waiting_after_the_timeout(env):
    loop = lockstep(env, command_timeout_s=0.5)
    loop.start()
    loop.command(efforts(0))
    start = 10**9
    assert loop.reset(now_ns=start) == NOTHING
    assert loop.reset(now_ns=start + 1) == NOTHING  # still due, still one episode ahead
    assert loop.requested_episode_id == 2
    assert loop.tick(start + 499_000_000) == NOTHING
    assert loop.tick(start + 500_000_000) == STATE
    assert loop.episode_id == 2 and loop.observation_ns == 0 and loop.awaiting_command


def test_pause_holds_commands_and_step_allows_step_count_steps(env, ref_env, dt_ns):
    loop = lockstep(env, step_count=2)
    loop.start()
    with pytest.raises(ValueError, match='pause it'):
        loop.step()
    loop.pause(True)
    assert loop.command(efforts(0)) == NOTHING  # held
    assert loop.observation_ns == 0
    assert loop.step() == STATE  # the held command, one of two allowed steps
    assert loop.observation_ns == dt_ns and loop.step_budget == 1
    assert loop.command(efforts(1)) == STATE and loop.step_budget == 0
    assert loop.command(efforts(2)) == NOTHING  # budget spent: held
    assert loop.observation_ns == 2 * dt_ns
    assert loop.pause(False) == STATE  # resuming applies it
    assert loop.observation_ns == 3 * dt_ns
    # each held command was applied once, in order: the state of the three steps
    np.testing.assert_array_equal(state_of(env),
                                  reference(ref_env, [efforts(k) for k in range(3)])[0])


def test_realtime_holds_the_last_command_then_the_watchdog_zeroes_it(env):
    loop = SimLoop(env, 'realtime', episode_seed=SEED, command_timeout_s=0.3)
    assert loop.tick(0) == STATE  # first tick: the episode starts
    assert loop.tick(1) == STATE and not loop.watchdog_tripped  # no command yet: zeros
    np.testing.assert_array_equal(loop.efforts, np.zeros(13))
    t = 10**9
    assert loop.command(efforts(0), now_ns=t) == NOTHING  # applied at the next tick
    for now in (t + 20_000_000, t + 300_000_000):
        assert loop.tick(now) == STATE and not loop.watchdog_tripped
        np.testing.assert_array_equal(loop.efforts, efforts(0))
    assert loop.tick(t + 300_000_001) == STATE
    assert loop.watchdog_tripped
    np.testing.assert_array_equal(loop.efforts, np.zeros(13))
    loop.command(efforts(1), now_ns=t + 400_000_000)
    assert not loop.watchdog_tripped
    loop.tick(t + 420_000_000)
    np.testing.assert_array_equal(loop.efforts, efforts(1))


def test_realtime_resets_an_ended_episode_and_steps_only_its_budget_when_paused(env, dt_ns):
    loop = SimLoop(env, 'realtime', episode_seed=SEED, max_steps=2, step_count=1)
    loop.start()
    assert loop.tick(0) == STATE
    out = loop.tick(1)
    assert out.state and out.result is not None and out.result.length == 2
    assert loop.tick(2) == STATE and loop.episode_id == 2 and loop.observation_ns == 0
    loop.pause(True)
    assert loop.tick(3) == NOTHING and loop.observation_ns == 0
    loop.step()
    assert loop.tick(4) == STATE and loop.observation_ns == dt_ns
    assert loop.tick(5) == NOTHING


def test_unknown_mode_is_refused(env):
    with pytest.raises(ValueError, match='expected lockstep or realtime'):
        SimLoop(env, 'fast')
