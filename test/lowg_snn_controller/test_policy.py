"""Policies (thesis 4.1): genome layout, batch invariance, decoding, state handling."""
import json

import numpy as np
import pytest

from lowg_snn_controller import make_policy, policy_from_description
from lowg_snn_controller.config import load_config, validate
from lowg_snn_controller.layers import GEMM_BLOCK_ROWS, linear, padded_rows

ARCHS = ('snn', 'rnn', 'mlp')


def expected_size(arch, n, a, neuron_params=3):
    pre = n * 2 * n + 2 * n + 2 * n * n + n
    if arch == 'mlp':
        i = 4 * n
        return 3 * (i * i + i) + i * a + a
    if arch == 'rnn':
        r = 2 * n
        return pre + (n + r + a) * r + r + (r + a) * a + a
    c = 2 * n
    return (pre + n * n + (n + c + a) * c + (c + a) * a
            + neuron_params * (n + c + a) + a)


@pytest.mark.parametrize('arch', ARCHS)
@pytest.mark.parametrize('dims', [(35, 13), (105, 8), (3, 1)])
def test_genome_size_and_layout(arch, dims):
    policy = make_policy(arch, *dims)
    assert policy.genome_size == expected_size(arch, *dims)
    covered = np.zeros(policy.genome_size, dtype=int)
    for piece in policy.layout.values():
        covered[piece] += 1
    assert (covered == 1).all()  # slices tile the genome exactly
    genomes = policy.init_genomes(np.random.default_rng(0), 4)
    assert genomes.shape == (4, policy.genome_size) and genomes.dtype == np.float64
    assert np.array_equal(genomes, policy.init_genomes(np.random.default_rng(0), 4))


def test_rover_genome_sizes_are_stable():
    sizes = {arch: make_policy(arch, 35, 13).genome_size for arch in ARCHS}
    assert sizes == {'snn': 15936, 'rnn': 14427, 'mlp': 61053}


def test_neuron_params_initialised_inside_bounds():
    policy = make_policy('snn', 5, 2)
    genomes = policy.init_genomes(np.random.default_rng(1), 50)
    bounds = load_config().neurons.berland.bounds
    for name in ('a', 'b', 'c'):
        low, high = getattr(bounds, name)
        values = genomes[:, policy.layout[f'l2.{name}']]
        assert values.min() >= low and values.max() <= high
    # out-of-range genes are clipped on unpack
    genomes[:, policy.layout['l1.a']] = 7.0
    assert (policy.unpack(genomes).arrays['l1.a'] == 1.0).all()


def run(policy, genomes, observations, with_state=False):
    """Actions (steps, P, E, act) of the genomes on observations (steps, P, E, obs)."""
    params = policy.unpack(genomes)
    state = policy.initial_state(*observations.shape[1:3])
    actions = []
    for obs in observations:
        action, state = policy.step(params, state, obs)
        actions.append(action)
    return (np.stack(actions), state) if with_state else np.stack(actions)


@pytest.mark.parametrize('dtype', ('float32', 'float64'))
@pytest.mark.parametrize('arch', ARCHS)
def test_batch_invariance_bit_identical(arch, dtype):
    policy = make_policy(arch, 35, 13, {'common': {'dtype': dtype}})
    rng = np.random.default_rng(42)
    steps, P, E = 50, 100, 15
    genomes = policy.init_genomes(rng, P)
    observations = rng.normal(0.0, 2.0, (steps, P, E, 35))
    batch, batch_state = run(policy, genomes, observations, with_state=True)
    assert np.abs(batch).max() > 0.05  # the networks do respond
    for p, e in ((0, 0), (37, 14), (99, 7)):
        alone, state = run(policy, genomes[p:p + 1], observations[:, p:p + 1, e:e + 1],
                           with_state=True)
        assert np.array_equal(alone[:, 0, 0], batch[:, p, e]), (arch, p, e)
        for name in state:  # continuous internals too (SNN memories and thresholds)
            assert np.array_equal(state[name][0, 0], batch_state[name][p, e]), (arch, name)
    sub = run(policy, genomes[10:13], observations[:, 10:13, :9])  # other P and E
    assert np.array_equal(sub, batch[:, 10:13, :9])


@pytest.mark.parametrize('arch', ARCHS)
def test_batch_invariance_large_population(arch):
    policy = make_policy(arch, 10, 4)
    rng = np.random.default_rng(7)
    steps, P = 20, 1500
    genomes = policy.init_genomes(rng, P)
    observations = rng.normal(0.0, 2.0, (steps, P, 1, 10))
    batch = run(policy, genomes, observations)
    for p in (0, 731, 1499):
        alone = run(policy, genomes[p:p + 1], observations[:, p:p + 1])
        assert np.array_equal(alone, batch[:, p:p + 1])
    episodes = 2 * GEMM_BLOCK_ROWS + 3
    wide = run(policy, genomes[731:732], np.repeat(observations[:, 731:732], episodes, axis=2))
    assert np.array_equal(wide[:, :, 5], batch[:, 731])


@pytest.mark.parametrize('dtype', (np.float32, np.float64))
@pytest.mark.parametrize('fan_in, fan_out', [(70, 35), (35, 35), (118, 70), (83, 13), (9, 1)])
def test_linear_rows_do_not_depend_on_batch(fan_in, fan_out, dtype):
    """The BLAS call shape is fixed, so a row gets the same bits in any batch (layers.py)."""
    rng = np.random.default_rng(fan_in)
    weight = rng.normal(size=(3, fan_in, fan_out)).astype(dtype)
    x = rng.normal(size=(3, 4 * GEMM_BLOCK_ROWS, fan_in)).astype(dtype)
    full = linear(x, weight)
    for rows in range(1, 4 * GEMM_BLOCK_ROWS + 1):
        padded = np.zeros((3, padded_rows(rows), fan_in), dtype)
        padded[:, :rows] = x[:, -rows:]
        assert np.array_equal(linear(padded, weight)[:, :rows], full[:, -rows:]), rows
    one = np.zeros((1, GEMM_BLOCK_ROWS, fan_in), dtype)
    one[0, 0] = x[2, 5]
    assert np.array_equal(linear(one, weight[2:3])[0, 0], full[2, 5])


def test_snn_no_spikes_means_zero_action():
    policy = make_policy('snn', 8, 3)
    rng = np.random.default_rng(3)
    genomes = policy.init_genomes(rng, 4)
    genomes[:, policy.layout['l3.weight']] = 0.0  # L3 gets no current: it never spikes
    observations = rng.normal(0.0, 3.0, (30, 4, 5, 8))
    actions = run(policy, genomes, observations)
    assert np.array_equal(actions, np.zeros_like(actions))
    # with input the same genomes (weights restored) do move
    genomes[:, policy.layout['l3.weight']] = 5.0
    assert np.abs(run(policy, genomes, observations)).max() > 0.1


def test_snn_decoding_is_sine_of_gain_times_spike_frequency():
    """Thesis 2.3.1 "Function of the output spikes": the spikes of the last N steps are a
    ring whose oldest step this step's spikes replace; the count follows, and the action is
    sin(gain * count / N)."""
    policy = make_policy('snn', 8, 3, {'snn': {'spike_train_length': 7}})
    rng = np.random.default_rng(4)
    params = policy.unpack(policy.init_genomes(rng, 5)).arrays
    train = rng.random((5, 6, 7, 3)) < 0.3
    cursor = rng.integers(0, 7, (5, 6))
    spikes = rng.random((5, 6, 3)) < 0.3
    count = train.sum(axis=2, dtype=np.int64)
    action, new_train, new_cursor, new_count = policy.network.decode(
        train, cursor, spikes, count, params['out.sine_table'], params['out.gain'])
    expected_train = train.copy()
    for p, e in np.ndindex(5, 6):
        expected_train[p, e, cursor[p, e]] = spikes[p, e]
    assert np.array_equal(new_train, expected_train)
    assert np.array_equal(new_cursor, (cursor + 1) % 7)
    assert np.array_equal(new_count, expected_train.sum(axis=2))
    gain = params['out.gain']  # the network's dtype, as the frequency k / N is made
    assert np.array_equal(action, np.sin(gain * (new_count / 7).astype(gain.dtype)))
    # a count no train can hold (a state built by hand) still follows the rule
    count[0, 0, 0] = 50
    action, _, _, new_count = policy.network.decode(
        train, cursor, spikes, count, params['out.sine_table'], params['out.gain'])
    assert np.isclose(action[0, 0, 0], np.sin(gain[0, 0, 0] * new_count[0, 0, 0] / 7))


def test_snn_output_frequency_counts_the_last_n_steps():
    """Along an episode, the decoded count is the number of L3 spikes in the last N steps
    (a longer train would keep more)."""
    policy = make_policy('snn', 6, 2, {'snn': {'spike_train_length': 4}})
    rng = np.random.default_rng(8)
    genomes = policy.init_genomes(rng, 2)
    genomes[:, policy.layout['l3.weight']] = 2.0  # L3 fires often, not always
    params = policy.unpack(genomes)
    state = policy.initial_state(2, 3)
    fired = []
    for _ in range(12):
        _, state = policy.step(params, state, rng.normal(0, 3, (2, 3, 6)))
        fired.append(state['l3.spikes'])
        window = np.sum(fired[-4:], axis=0)
        assert np.array_equal(state['l3.count'], window)
    assert 0 < np.sum(fired) < np.size(fired)


@pytest.mark.parametrize('arch', ARCHS)
def test_actions_bounded_and_finite_for_bad_observations(arch):
    policy = make_policy(arch, 6, 2)
    rng = np.random.default_rng(0)
    genomes = policy.init_genomes(rng, 3) * 50.0  # large weights saturate
    observations = rng.normal(0.0, 1e3, (10, 3, 4, 6))
    observations[2, 0, 0, 0] = np.nan
    observations[3, 1, 2, :] = np.inf
    observations[4, 2, 1, 3] = -np.inf
    before = observations.copy()
    actions = run(policy, genomes, observations)
    assert np.array_equal(observations, before, equal_nan=True)  # obs untouched
    assert actions.shape == (10, 3, 4, 2)
    assert np.isfinite(actions).all()
    assert actions.min() >= -1.0 and actions.max() <= 1.0


@pytest.mark.parametrize('arch', ARCHS)
def test_step_is_pure_and_reset_state(arch):
    policy = make_policy(arch, 5, 2)
    rng = np.random.default_rng(5)
    params = policy.unpack(policy.init_genomes(rng, 3))
    state = policy.initial_state(3, 4)
    for _ in range(6):
        _, state = policy.step(params, state, rng.normal(0, 2, (3, 4, 5)))
    frozen = {k: v.copy() for k, v in state.items()}
    obs = rng.normal(0, 2, (3, 4, 5))
    first, _ = policy.step(params, state, obs)
    second, _ = policy.step(params, state, obs)
    assert np.array_equal(first, second)
    mask = np.zeros((3, 4), dtype=bool)
    mask[1, 2] = mask[0, 0] = True
    reset = policy.reset_state(state, mask)
    initial = policy.initial_state(3, 4)
    changed = False
    for name in state:
        assert np.array_equal(state[name], frozen[name])  # input untouched
        assert np.array_equal(reset[name][mask], initial[name][mask])
        assert np.array_equal(reset[name][~mask], state[name][~mask])
        changed |= not np.array_equal(state[name][mask], initial[name][mask])
    assert changed
    # a reset row acts exactly like a fresh episode
    fresh, _ = policy.step(params, policy.initial_state(3, 4), obs)
    after_reset, _ = policy.step(params, reset, obs)
    assert np.array_equal(after_reset[mask], fresh[mask])


@pytest.mark.parametrize('arch', ARCHS)
def test_description_round_trip(arch):
    policy = make_policy(arch, 7, 3, config={'snn': {'spike_train_length': 6},
                                             'mlp': {'hidden_factor': 2}})
    description = json.loads(json.dumps(policy.description()))
    rebuilt = policy_from_description(description)
    assert (rebuilt.arch, rebuilt.obs_dim, rebuilt.act_dim) == (arch, 7, 3)
    assert rebuilt.genome_size == policy.genome_size and rebuilt.layout == policy.layout
    rng = np.random.default_rng(2)
    genomes = policy.init_genomes(rng, 2)
    observations = rng.normal(0, 1, (8, 2, 3, 7))
    assert np.array_equal(run(policy, genomes, observations), run(rebuilt, genomes, observations))
    with pytest.raises(ValueError, match='genome_size'):
        policy_from_description(dict(description, genome_size=policy.genome_size + 1))


@pytest.mark.parametrize('arch', ARCHS)
def test_dtype_float32_by_default_float64_on_request_and_for_older_genome_files(arch):
    """common.dtype: the networks compute in float32 unless asked for float64; a
    description written before the option existed (no common.dtype) rebuilds the float64
    network it was evolved with. Actions are float64 either way."""
    rng = np.random.default_rng(6)
    genomes = make_policy(arch, 7, 3).init_genomes(rng, 2)
    observations = rng.normal(0, 3, (30, 2, 3, 7))
    by_dtype = {}
    for dtype in ('float32', 'float64'):
        policy = make_policy(arch, 7, 3, config={'common': {'dtype': dtype}})
        params = policy.unpack(genomes)
        state = policy.initial_state(2, 3)
        floats = [v for v in state.values() if v.dtype.kind == 'f']
        assert floats and all(v.dtype == np.dtype(dtype) for v in floats)
        action, _ = policy.step(params, state, observations[0])
        assert action.dtype == np.float64
        by_dtype[dtype] = run(policy, genomes, observations)
    assert make_policy(arch, 7, 3).network.dtype == np.float32
    assert not np.array_equal(by_dtype['float32'], by_dtype['float64'])
    if arch != 'snn':  # a spike that fires in one precision only changes an SNN's course
        np.testing.assert_allclose(by_dtype['float32'], by_dtype['float64'], atol=1e-3)
    description = make_policy(arch, 7, 3, config={'common': {'dtype': 'float64'}}).description()
    del description['config']['common']['dtype']
    older = policy_from_description(description)
    assert older.network.dtype == np.float64
    assert np.array_equal(run(older, genomes, observations), by_dtype['float64'])
    with pytest.raises(ValueError, match='common.dtype'):
        make_policy(arch, 7, 3, config={'common': {'dtype': 'float16'}})


def test_config_overrides_and_validation():
    izh = make_policy('snn', 4, 2, config={'snn': {'neuron_model': 'izhikevich'}})
    lif = make_policy('snn', 4, 2, config={'snn': {'neuron_model': 'lif'}})
    assert izh.genome_size == expected_size('snn', 4, 2, neuron_params=8)
    assert lif.genome_size == expected_size('snn', 4, 2, neuron_params=2)
    assert 'l2.threshold' in izh.layout
    bigger = make_policy('snn', 4, 2, config={'snn': {'context_factor': 3}})
    assert bigger.layout['l2.a'].stop - bigger.layout['l2.a'].start == 12
    for bad, message in (({'snn': {'bogus': 1}}, "unknown key 'snn.bogus'"),
                         ({'snn': {'spike_train_length': 'ten'}}, 'expected int'),
                         ({'mlp': {'history': 2.5}}, 'expected int'),
                         ({'snn': {'neuron_model': 'hh'}}, 'unknown model'),
                         ({'neurons': {'berland': {'bounds': {'a': [1, 0]}}}}, 'low <= high')):
        with pytest.raises(ValueError, match=message) as info:
            make_policy('snn', 4, 2, config=bad)
        assert '\n' not in str(info.value)
    with pytest.raises(ValueError, match='unknown arch'):
        make_policy('cnn', 4, 2)
    assert validate(None) == load_config()  # controllers.yaml holds the defaults


def test_bad_config_file(tmp_path):
    path = tmp_path / 'controllers.yaml'
    path.write_text('snn:\n  spike_train_length: [1, 2]\n')
    with pytest.raises(ValueError, match='spike_train_length: expected int'):
        load_config(path)
    path.write_text('snn: [\n')
    with pytest.raises(ValueError, match='not valid YAML'):
        load_config(path)


def test_step_checks_shapes():
    policy = make_policy('rnn', 4, 2)
    params = policy.unpack(policy.init_genomes(np.random.default_rng(0), 2))
    state = policy.initial_state(2, 3)
    with pytest.raises(ValueError, match='obs'):
        policy.step(params, state, np.zeros((2, 3, 5)))
    with pytest.raises(ValueError, match='state'):
        policy.step(params, policy.initial_state(2, 4), np.zeros((2, 3, 4)))
