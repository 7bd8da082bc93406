"""The project's figures (matplotlib, Agg, imported on first use; PNG written atomically).

A run's (:mod:`lowg_evolution.evolution`, ``lowg-evaluate --boxplot``): its fitness over
generations (:func:`plot_fitness`) and box plots of final tests (:func:`plot_boxes`),
thesis 4.4. A study report's (:mod:`lowg_evolution.study.report`): fitness curves (best
fitness over generations, the thesis' Figs 11, 13, 15, 18, 23, 25, 28, 36), box plots of
the final tests (Figs 12, 14, 16, 17, 19, 22, 24, 27, 29, 37, 38), initial-population
distributions (Figs 26, 31, 35), the grid search's top 12 (Figs 32-34) and the time per
epoch (Table 16).
"""
import io
from pathlib import Path

import numpy as np

from lowg_evolution.run_files import atomic_write_bytes


def _pyplot():
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> None:
    buffer = io.BytesIO()
    fig.savefig(buffer, format='png', dpi=110, bbox_inches='tight')
    atomic_write_bytes(path, buffer.getvalue())
    _pyplot().close(fig)


def curves(series: dict, path: Path, title: str) -> None:
    """``series``: label -> list of (generation (G,), best (G,)) arrays, one per seed; seeds
    of one label share a colour (the first solid, the others thinner)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    for index, (label, runs) in enumerate(series.items()):
        colour = f'C{index % 10}'
        for k, (generation, best) in enumerate(runs):
            ax.plot(generation, best, color=colour, lw=1.6 if k == 0 else 0.8,
                    alpha=1.0 if k == 0 else 0.6, label=label if k == 0 else None)
    ax.set_xlabel('generation')
    ax.set_ylabel('best fitness')
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    if any(series.values()):
        ax.legend(fontsize=7, ncol=2)
    _save(fig, path)


def boxes(samples: dict, path: Path, title: str, ylabel: str = 'final test return') -> None:
    """One box per label of ``samples`` (label -> 1-D array)."""
    plt = _pyplot()
    labels = list(samples)
    fig, ax = plt.subplots(figsize=(max(4.0, 1.1 * len(labels) + 1.5), 4.2))
    if labels:
        ax.boxplot([np.asarray(samples[k], dtype=float) for k in labels])
        ax.set_xticks(range(1, len(labels) + 1), labels, rotation=30 if len(labels) > 4 else 0,
                      ha='right' if len(labels) > 4 else 'center', fontsize=8)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3, axis='y')
    _save(fig, path)


def distributions(samples: dict, path: Path, title: str) -> None:
    """Overlaid histograms of the initial populations' fitness (label -> 1-D array)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7.0, 4.0))
    finite = [np.asarray(v)[np.isfinite(v)] for v in samples.values()]
    every = np.concatenate(finite) if finite else np.zeros(0)
    bins = np.linspace(every.min(), every.max(), 30) if every.size and np.ptp(every) > 0 else 10
    for index, (label, values) in enumerate(zip(samples, finite)):
        ax.hist(values, bins=bins, alpha=0.45, color=f'C{index % 10}',
                label=f'{label} (n={values.size})')
    ax.set_xlabel('fitness of the initial individuals (mean of the evaluation episodes)')
    ax.set_ylabel('individuals')
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    if samples:
        ax.legend(fontsize=8)
    _save(fig, path)


def bars(values: dict, path: Path, title: str, ylabel: str) -> None:
    """One bar per label (label -> number)."""
    plt = _pyplot()
    labels = list(values)
    fig, ax = plt.subplots(figsize=(max(4.0, 0.8 * len(labels) + 1.5), 3.8))
    ax.bar(range(len(labels)), [values[k] for k in labels], color='C0')
    ax.set_xticks(range(len(labels)), labels, rotation=30, ha='right', fontsize=8)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3, axis='y')
    _save(fig, path)


def plot_fitness(rows: list[dict], path: Path, title: str) -> None:
    """A run's best and mean fitness per generation (history.csv's ``rows``); epoch
    re-tests as markers."""
    plt = _pyplot()
    gens = [r['generation'] for r in rows]
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(gens, [r['best'] for r in rows], label='best', color='tab:red')
    ax.plot(gens, [r['mean'] for r in rows], label='mean', color='tab:blue', alpha=0.8)
    retests = [(r['generation'], r['retest_best']) for r in rows if r.get('retest_best') != '']
    if retests:
        ax.scatter(*zip(*retests), marker='D', color='black', zorder=3,
                   label='epoch re-test (best)')
    ax.set_xlabel('generation')
    ax.set_ylabel('fitness (mean episode return)')
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    _save(fig, Path(path))


def plot_boxes(returns: dict[str, list[float]], path: Path, title: str) -> None:
    """One box per genome of its per-episode returns (``lowg-evaluate --plot``)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(max(4, 1.6 * len(returns)), 4))
    ax.boxplot(list(returns.values()))
    ax.set_xticks(range(1, len(returns) + 1), list(returns), rotation=15)
    ax.set_ylabel('episode return')
    ax.set_title(title)
    ax.grid(alpha=0.3, axis='y')
    _save(fig, Path(path))
