"""GraphEvaluator's sharing out of episodes between graphs, with stand-in clients (the
ROS side of the same is tested for real in test/ros): every (genome, seed) is run once
and lands in its place, and one graph's failure stops the others early."""
import time
from types import SimpleNamespace

import numpy as np
import pytest

from lowg_evolution.graph_evaluator import GraphEvaluator


class ScriptedClient:
    """Answers like EvolutionClient: the return of an episode is its seed plus 1000 x the
    genome's first gene, so that every result shows where it came from."""

    def __init__(self, fail=False, seconds_per_episode=0.0):
        self.fail, self.seconds = fail, seconds_per_episode
        self.genome, self.episodes, self.swaps = None, 0, 0

    def swap_genome(self, genome):
        self.genome, self.swaps = genome, self.swaps + 1

    def run_episode(self, seed):
        if self.fail:
            raise TimeoutError('no answer from /lowg_1/lowg_sim/reset within 2 s')
        time.sleep(self.seconds)
        self.episodes += 1
        return float(seed + 1000 * self.genome[0]), 7, False


def evaluator(clients):
    ev = object.__new__(GraphEvaluator)  # no processes: the clients stand in for them
    ev.clients, ev._swaps = clients, [0] * len(clients)
    ev.policy = SimpleNamespace(genome_size=2)
    ev._write_genome = lambda g, genome: genome
    return ev


@pytest.mark.parametrize(('population', 'seeds', 'graphs'), [
    (5, [3, 4], 2), (1, [3, 4, 5], 2), (1, [9], 3), (3, [1, 2], 4), (0, [1], 2), (2, [], 2)])
def test_every_episode_runs_once_in_its_place(population, seeds, graphs):
    clients = [ScriptedClient() for _ in range(graphs)]
    genomes = np.arange(population, dtype=float)[:, None] * np.ones((1, 2))
    results = evaluator(clients).evaluate(genomes, seeds)
    expected = np.asarray(seeds, dtype=float)[None, :] + 1000 * np.arange(population)[:, None]
    assert results.returns.shape == (population, len(seeds))
    np.testing.assert_array_equal(results.returns, expected)
    assert (results.lengths == 7).all()
    assert sum(c.episodes for c in clients) == population * len(seeds)


def test_one_graph_failing_stops_the_others_after_their_episode():
    healthy, failing = ScriptedClient(seconds_per_episode=0.01), ScriptedClient(fail=True)
    genomes = np.zeros((40, 2))
    with pytest.raises(TimeoutError, match='/lowg_1/'):
        evaluator([healthy, failing]).evaluate(genomes, np.arange(5))
    assert healthy.episodes < 100  # of the 200 there were: it did not run on to the end
