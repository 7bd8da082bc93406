"""The compiled passes (snn_kernels.py, dense_kernels.py) give the bits of their NumPy
definitions: the SNN step pure or updating its state in place, the bias and ReLU pass,
the observation sanitising pass."""
import numpy as np
import pytest

from lowg_snn_controller import dense_kernels, layers, make_policy

DTYPES = ('float64', 'float32')


def reference_policy(obs_dim, act_dim, config):
    """An SNN policy whose network steps through its NumPy definition
    (``SNNNetwork.reference_step``) instead of the compiled pass."""
    pol = make_policy('snn', obs_dim, act_dim, config)
    pol.network.step = pol.network.reference_step
    return pol


def episode(pol, genomes, observations, resets, reuse_state=False):
    """Actions and final state of ``observations (T, P, E, obs)``; rows in ``resets[t]``
    restart before step t."""
    params = pol.unpack(genomes)
    state = pol.initial_state(*observations.shape[1:3])
    actions = []
    for t, obs in enumerate(observations):
        if t in resets:
            state = pol.reset_state(state, resets[t])
        action, state = pol.step(params, state, obs, reuse_state=reuse_state)
        actions.append(action)
    return np.array(actions), state


def hard_inputs(rng, steps, P, E, obs_dim):
    observations = rng.normal(0.0, 3.0, (steps, P, E, obs_dim))
    observations[3, 0, 0, :3] = np.nan, np.inf, -np.inf
    observations[5, -1, -1, 0] = 1e9
    resets = {9: rng.random((P, E)) < 0.3}
    return observations, resets


@pytest.mark.parametrize('dtype', DTYPES)
@pytest.mark.parametrize('sizes', [(35, 13, 10), (6, 2, 3)])
def test_compiled_snn_step_is_the_numpy_definition(dtype, sizes):
    """Rover sizes and small ones, spiking hard, with non-finite observations and rows
    that restart: the compiled path (pure and in place) and the NumPy one agree bit for
    bit, in actions and in every state array."""
    obs_dim, act_dim, length = sizes
    config = {'common': {'dtype': dtype}, 'snn': {'spike_train_length': length}}
    rng = np.random.default_rng(11)
    observations, resets = hard_inputs(rng, 24, 3, 5, obs_dim)
    pol = reference_policy(obs_dim, act_dim, config)
    genomes = pol.init_genomes(rng, 3) * 2.0  # strong weights: many spikes
    want_actions, want_state = episode(pol, genomes, observations, resets)
    compiled = make_policy('snn', obs_dim, act_dim, config)
    assert compiled.network.compiled
    # biases and neuron parameters are read in place as (P, 1, n)
    assert compiled.network.row_vectors == frozenset({'out.gain'})
    for reuse_state in (False, True):
        actions, state = episode(compiled, genomes, observations, resets, reuse_state)
        np.testing.assert_array_equal(actions, want_actions)
        assert state.keys() == want_state.keys()
        for name, value in state.items():
            assert value.dtype == want_state[name].dtype, name
            np.testing.assert_array_equal(value, want_state[name], err_msg=name)
    spikes = np.concatenate([want_state['l2.spikes'].ravel(), want_state['l3.train'].ravel()])
    assert 0.02 < spikes.mean() < 0.98  # the comparison saw spikes and silences


def test_reuse_state_updates_the_snn_state_in_place():
    pol = make_policy('snn', 35, 13)
    rng = np.random.default_rng(13)
    params = pol.unpack(pol.init_genomes(rng, 2))
    state = pol.initial_state(2, 8)
    obs = rng.normal(0.0, 3.0, (2, 8, 35))
    pure_action, pure_state = pol.step(params, state, obs)
    for name, value in pure_state.items():
        assert not np.shares_memory(value, state[name])
    action, new_state = pol.step(params, state, obs, reuse_state=True)
    np.testing.assert_array_equal(action, pure_action)
    for name, value in new_state.items():
        assert value is state[name]
        np.testing.assert_array_equal(value, pure_state[name])


@pytest.mark.parametrize('dtype', (np.float64, np.float32))
@pytest.mark.parametrize('bias_rows', (1, 8))
def test_bias_and_relu_pass_is_numpy(dtype, bias_rows):
    rng = np.random.default_rng(14)
    x = rng.normal(size=(3, 8, 5)).astype(dtype)
    weight = rng.normal(size=(3, 5, 7)).astype(dtype)
    bias = rng.normal(size=(3, bias_rows, 7)).astype(dtype)
    x[0, 0, 0] = np.nan
    x[1, 2, 3] = np.inf
    bias[2, 0, :2] = -np.matmul(x[2, :1], weight[2])[0, :2]  # exact zeros before the ReLU
    with np.errstate(invalid='ignore'):
        plain = np.matmul(x, weight) + bias
        for relu in (False, True):
            got = layers.linear(x, weight, bias, relu=relu)
            want = np.maximum(plain, 0.0) if relu else plain
            assert got.dtype == dtype
            np.testing.assert_array_equal(got, want)
    # NumPy's maximum turns -0.0 into 0.0 and keeps NaN: so does the compiled pass
    out = np.array([[[-0.0, np.nan, -1.0, 2.0]]], dtype)
    want = np.maximum(out + dtype(-0.0), 0.0)
    dense_kernels.add_bias(out, np.full((1, 1, 4), -0.0, dtype), True)
    np.testing.assert_array_equal(out, want)
    np.testing.assert_array_equal(np.signbit(out), np.signbit(want))


def test_a_bias_the_compiled_pass_cannot_read_is_refused():
    """The pass reads without bounds checks: a bias of another shape is refused in one
    line, never read past its end."""
    x, weight = np.zeros((2, 8, 3)), np.zeros((2, 3, 4))
    for shape in ((2, 1, 5), (2, 3, 4), (1, 1, 4), (4,)):
        with pytest.raises(ValueError, match=r'bias of shape .* expected \(2, 1 or 8, 4\)'):
            layers.linear(x, weight, np.zeros(shape))


@pytest.mark.parametrize('dtype', ('float64', 'float32'))
def test_observation_sanitising_pass_is_numpy(dtype):
    pol = make_policy('mlp', 6, 2, {'common': {'dtype': dtype, 'obs_clip': 50.0}})
    obs = np.array([np.nan, np.inf, -np.inf, 1e300, -0.0, 49.999, -50.0, 1e-310, 3.3])
    got = pol._sanitized(obs.reshape(3, 3)[:, ::-1])  # a non-contiguous view too
    want = np.minimum(np.maximum(obs, -50.0), 50.0)
    want[np.isnan(want)] = 0.0
    want = want.astype(dtype).reshape(3, 3)[:, ::-1]
    assert got.dtype == np.dtype(dtype)
    np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(np.signbit(got), np.signbit(want))


@pytest.mark.parametrize('dtype', DTYPES)
def test_a_neuron_at_exactly_its_threshold_spikes_in_both_paths(dtype):
    """Thesis 2.3: a spike when m >= t. With L1's weights zero its current is exactly 0, so
    a memory equal to the threshold meets it exactly."""
    config = {'common': {'dtype': dtype}}
    genomes = make_policy('snn', 6, 2, config).init_genomes(np.random.default_rng(15), 2)
    obs = np.random.default_rng(16).normal(size=(2, 8, 6))
    results = []
    for pol in (reference_policy(6, 2, config), make_policy('snn', 6, 2, config)):
        genomes[:, pol.layout['l1.weight']] = 0.0
        state = pol.initial_state(2, 8)
        state['l1.m'][...] = state['l1.t'][...] = 0.75
        results.append(pol.step(pol.unpack(genomes), state, obs))
    (want_action, want), (got_action, got) = results
    np.testing.assert_array_equal(got_action, want_action)
    for name in want:
        np.testing.assert_array_equal(got[name], want[name], err_msg=name)
    assert np.all(got['l1.m'] == 0.0)  # every L1 neuron fired and was reset
