"""The SNN's input stratum mapping: dense, or one-to-one (thesis 4.1)."""
import numpy as np

from lowg_snn_controller import make_policy
from lowg_snn_controller.policy import RowController


def _policies():
    dense = make_policy('snn', 35, 13)
    diagonal = make_policy('snn', 35, 13, {'snn': {'input_mapping': 'one_to_one'}})
    return dense, diagonal


def test_one_to_one_has_one_input_weight_per_observation():
    dense, diagonal = _policies()
    assert dense.genome_size - diagonal.genome_size == 35 * 35 - 35
    assert diagonal.description()['config']['snn']['input_mapping'] == 'one_to_one'


def test_one_to_one_acts_as_the_dense_network_with_a_diagonal_input_matrix():
    dense, diagonal = _policies()
    rng = np.random.default_rng(2)
    genome = diagonal.init_genomes(rng, 1)[0] * 3.0  # enough drive for spikes
    as_dense = np.empty(dense.genome_size)
    for name, where in diagonal.layout.items():
        if name == 'l1.weight':
            as_dense[dense.layout[name]] = np.diag(genome[where]).ravel()
        else:
            as_dense[dense.layout[name]] = genome[where]
    one, two = RowController(diagonal, genome[None], 2), RowController(dense, as_dense[None], 2)
    moved = 0.0
    for _ in range(30):
        obs = rng.normal(size=(2, 35)) * 5
        a, b = one.act(obs), two.act(obs)
        assert np.array_equal(a, b)
        moved += np.abs(a).sum()
    assert moved > 0  # the comparison saw spikes, not only silence
