"""What recording the gait metrics costs an evaluation (issue 19).

``python benchmarks/gait_cost.py GENOME.npz`` evaluates a genome on the Moon, 4 copies x 16
final-test episodes (64 environments, one physics thread), six times with and six times
without ``gait=True``, interleaved, and prints the median seconds of each and their ratio.
Only final tests, ``lowg-evaluate``, ``lowg-record`` and the calibration record the gait;
the generations of a run do not.
"""
import sys
import time

import numpy as np

from lowg_evolution.evaluation import BatchEvaluator, episode_seeds
from lowg_snn_controller import load_genome


def main(path: str) -> None:
    record = load_genome(path)
    evaluator = BatchEvaluator('moon', record.policy(), threads=1)
    seeds = episode_seeds(0, 0, 16, 2)
    genomes = np.repeat(record.genome[None], 4, axis=0)
    evaluator.evaluate(genomes, seeds)  # warm: envs built, kernels compiled
    times = {False: [], True: []}
    for _ in range(6):
        for gait in (False, True):
            start = time.perf_counter()
            evaluator.evaluate(genomes, seeds, gait=gait)
            times[gait].append(time.perf_counter() - start)
    evaluator.close()
    plain, with_gait = (float(np.median(times[k])) for k in (False, True))
    print(f'without gait {plain:.3f} s, with gait {with_gait:.3f} s, ratio '
          f'{with_gait / plain:.3f}')


if __name__ == '__main__':
    main(sys.argv[1])
