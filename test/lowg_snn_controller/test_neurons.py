"""Neuron models (thesis 2.3): exact Berland semantics and spiking behaviour."""
import numpy as np
import pytest

from lowg_snn_controller import berland_step
from lowg_snn_controller.config import DEFAULTS
from lowg_snn_controller.neurons import make_neuron_model, NEURON_MODELS


def berland_reference(m, t, current, a, b, c):
    '''Scalar transcription of thesis 2.3, "Controller Model".'''
    m = m + current
    if m >= t:
        spike = True
        t = t + b * m
        m = 0.0
    else:
        spike = False
        m = a * m
        t = t + b * m
    t = t + (c - t) * b / 2
    return m, t, spike


@pytest.mark.parametrize('shapes', [
    [(7,)] * 6,
    [(3, 4, 5)] * 6,
    [(2, 6, 9), (2, 6, 9), (2, 6, 9), (2, 1, 9), (2, 1, 9), (2, 1, 9)],  # params per neuron
    [(5, 8), (5, 8), (5, 8), (), (), ()],  # scalar params
])
def test_berland_step_matches_scalar_reference(shapes):
    rng = np.random.default_rng(len(shapes[3]))
    m = rng.normal(0.5, 1.0, shapes[0])
    t = rng.uniform(0.0, 1.5, shapes[1])
    current = rng.normal(0.0, 1.0, shapes[2])
    a = rng.uniform(0, 1, shapes[3])
    b = rng.uniform(0, 1, shapes[4])
    c = rng.uniform(0.1, 2, shapes[5])
    copies = [x.copy() for x in (m, t, current, a, b, c)]
    new_m, new_t, spikes = berland_step(m, t, current, a, b, c)
    for original, copy in zip((m, t, current, a, b, c), copies):
        assert np.array_equal(original, copy)  # inputs untouched
    full = np.broadcast_shapes(*shapes)
    assert new_m.shape == new_t.shape == spikes.shape == full
    assert spikes.dtype == bool
    args = [np.broadcast_to(x, full) for x in (m, t, current, a, b, c)]
    expected_spikes = 0
    for index in np.ndindex(full):
        ref_m, ref_t, ref_spike = berland_reference(*(float(x[index]) for x in args))
        assert new_m[index] == ref_m
        assert new_t[index] == ref_t  # bit-exact
        assert spikes[index] == ref_spike
        expected_spikes += ref_spike
    assert 0 < expected_spikes < np.prod(full)  # both branches exercised


def test_berland_step_non_finite_follows_the_literal_rule():
    args = ([np.inf, 0.0, -np.inf, 1.0], [1.0, 1.0, 1.0, 0.5], [0.0, 0.2, 0.0, 0.0],
            0.5, 0.5, 1.0)
    with np.errstate(invalid='ignore'):
        m, t, spikes = berland_step(*(np.asarray(x, dtype=float) for x in args))
        reference = [berland_reference(*(float(np.broadcast_to(x, (4,))[i]) for x in args))
                     for i in range(4)]
    assert spikes.tolist() == [r[2] for r in reference] == [True, False, False, True]
    assert np.array_equal(m, [r[0] for r in reference], equal_nan=True)
    assert np.array_equal(t, [r[1] for r in reference], equal_nan=True)


@pytest.mark.parametrize('name', sorted(NEURON_MODELS))
def test_models_spike_for_strong_input_only(name):
    model = make_neuron_model(name, DEFAULTS['neurons'][name])
    assert set(model.param_bounds) == set(model.param_names)
    rng = np.random.default_rng(0)
    shape = (4, 3, 6)
    params = {p: rng.uniform(*model.param_init_ranges[p], size=(4, 1, 6))
              for p in model.param_names}
    for current, expect_spikes in ((0.0, False), (200.0, True)):
        state = model.initial_state(shape)
        total = np.zeros(shape, dtype=int)
        for _ in range(20):
            state, spikes = model.step(state, np.full(shape, current), params)
            assert spikes.shape == shape and spikes.dtype == bool
            total += spikes
        if expect_spikes:
            assert (total > 0).all(), name
        else:
            assert (total == 0).all(), name


def test_unknown_neuron_model():
    with pytest.raises(ValueError, match='unknown neuron model'):
        make_neuron_model('hodgkin_huxley', {})


@pytest.mark.parametrize('dtype', [np.float64, np.float32])
def test_fused_berland_kernel_is_bit_identical_to_berland_step(dtype):
    from lowg_snn_controller.neurons import berland_kernels, berland_step_fused

    if berland_kernels() is None:
        pytest.skip('numba is not installed: the numpy path is the only one')
    rng = np.random.default_rng(5)
    shape = (7, 16, 70)
    m = rng.normal(size=shape).astype(dtype)
    t = rng.uniform(-0.5, 2.0, shape).astype(dtype)
    current = rng.normal(scale=2.0, size=shape).astype(dtype)
    a, b, c = (rng.uniform(low, high, shape).astype(dtype)
               for low, high in ((0, 1), (0, 1), (0.05, 4)))
    m.flat[::97] = np.inf
    current.flat[::89] = np.nan
    t.flat[::83] = -np.inf
    for got, want in zip(berland_step_fused(m, t, current, a, b, c),
                         berland_step(m, t, current, a, b, c)):
        assert got.dtype == want.dtype == (dtype if got.dtype != bool else bool)
        np.testing.assert_array_equal(got, want)
    assert berland_step_fused(m, t, current, a, b, c)[2].any()


@pytest.mark.parametrize('dtype', [np.float64, np.float32])
def test_fused_spiking_layer_is_bit_identical_to_spike_sum_then_berland_step(dtype):
    from lowg_snn_controller.neurons import berland_kernels

    if berland_kernels() is None:
        pytest.skip('numba is not installed: the numpy path is the only one')
    rng = np.random.default_rng(9)
    P, E, sizes, n = 5, 16, (35, 70, 13), 70
    spikes = [rng.random((P, E, k)) < rate for k, rate in zip(sizes, (0.3, 0.1, 0.5))]
    weight = rng.normal(size=(P, sum(sizes), n)).astype(dtype)
    state = {'m': rng.normal(size=(P, E, n)).astype(dtype),
             't': rng.uniform(-0.5, 2.0, (P, E, n)).astype(dtype)}
    state['m'].flat[::97] = np.inf
    params = {name: rng.uniform(low, high, (P, 1, n)).astype(dtype)
              for name, low, high in (('a', 0, 1), ('b', 0, 1), ('c', 0.05, 4))}
    neuron = make_neuron_model('berland', DEFAULTS['neurons']['berland'])
    got_state, got_spikes = neuron.step_from_spikes(state, spikes, weight, params)
    assert got_state['m'].dtype == got_state['t'].dtype == dtype
    inputs = np.concatenate(spikes, axis=2)
    current = np.zeros((P, E, n), dtype)  # the rule: the rows that spiked, in input order
    for k in range(inputs.shape[2]):
        current += np.where(inputs[:, :, k, None], weight[:, None, k, :], dtype(0))
    m, t, fired = berland_step(state['m'], state['t'], current, params['a'], params['b'],
                               params['c'])
    np.testing.assert_array_equal(got_state['m'], m)
    np.testing.assert_array_equal(got_state['t'], t)
    np.testing.assert_array_equal(got_spikes, fired)
    assert fired.any() and not fired.all()


@pytest.mark.parametrize('dtype', [np.float64, np.float32])
def test_spike_sums_without_numba_give_the_compiled_bits(dtype):
    """spike_linear's numpy path (taken without numba, or for more than three inputs) adds
    the rows in input order like the compiled kernel: the same bits in both dtypes."""
    from lowg_snn_controller.layers import spike_linear

    rng = np.random.default_rng(3)
    spikes = [rng.random((4, 8, k)) < 0.2 for k in (20, 15, 70, 13)]
    weight = rng.normal(size=(4, 118, 70)).astype(dtype)
    numpy_path = spike_linear(spikes, weight)  # four inputs: the numpy path
    compiled = spike_linear([np.concatenate(spikes[:2], axis=2)] + spikes[2:], weight)
    assert numpy_path.dtype == compiled.dtype == dtype
    np.testing.assert_array_equal(numpy_path, compiled)
