"""Neuron models (thesis 2.3): exact Berland semantics and spiking behaviour."""
import numpy as np
import pytest

from lowg_snn_controller import berland_kernels, berland_step
from lowg_snn_controller.config import ControllerConfig
from lowg_snn_controller.layers import spike_linear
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
    model = make_neuron_model(name, getattr(ControllerConfig().neurons, name))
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


def compiled_berland_step(m, t, current, a, b, c):
    """berland_kernels.update_row over same-shaped arrays of one float dtype."""
    dtype = m.dtype
    new_m, new_t = np.empty(m.size, dtype), np.empty(m.size, dtype)
    spikes = np.empty(m.size, dtype=bool)
    berland_kernels.update_row(*(x.ravel() for x in (m, t, current, a, b, c)), dtype.type(0.5),
                               new_m, new_t, spikes)
    return new_m.reshape(m.shape), new_t.reshape(m.shape), spikes.reshape(m.shape)


@pytest.mark.parametrize('dtype', [np.float64, np.float32])
def test_compiled_berland_rule_is_bit_identical_to_berland_step(dtype):
    """The same operations in the same order: the same bits, non-finite values included."""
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
    with np.errstate(invalid='ignore'):
        want = berland_step(m, t, current, a, b, c)
    got = compiled_berland_step(m, t, current, a, b, c)
    for got_part, want_part in zip(got, want):
        assert got_part.dtype == want_part.dtype == (dtype if want_part.dtype != bool else bool)
        np.testing.assert_array_equal(got_part, want_part)
    assert want[2].any() and not want[2].all()


@pytest.mark.parametrize('dtype', [np.float64, np.float32])
def test_spike_currents_are_the_rows_that_spiked_added_in_input_order(dtype):
    """spike_linear (compiled: it reads only the rows that spiked) gives the bits of adding
    ``spike * row`` input by input, in both dtypes, for any number of inputs."""
    rng = np.random.default_rng(3)
    spikes = [rng.random((4, 8, k)) < rate for k, rate in zip((20, 15, 70, 13),
                                                              (0.3, 0.1, 0.5, 0.2))]
    weight = rng.normal(size=(4, 118, 70)).astype(dtype)
    got = spike_linear(spikes, weight)
    inputs = np.concatenate(spikes, axis=2)
    want = np.zeros((4, 8, 70), dtype)
    for k in range(inputs.shape[2]):
        want += inputs[:, :, k, None] * weight[:, None, k, :]
    assert got.dtype == dtype
    np.testing.assert_array_equal(got, want)


def test_spike_currents_refuse_a_weight_of_the_wrong_fan_in():
    spikes = [np.zeros((2, 8, 5), dtype=bool), np.zeros((2, 8, 3), dtype=bool)]
    with pytest.raises(ValueError, match=r'expected \(2, 8, N\)'):
        spike_linear(spikes, np.zeros((2, 7, 4)))
