"""Figures of a run: fitness over generations, and box plots of final tests (thesis 4.4)."""
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402

from lowg_evolution.run_files import atomic_write_bytes  # noqa: E402


def _save(fig, path: Path) -> None:
    import io

    buffer = io.BytesIO()
    fig.savefig(buffer, format='png', dpi=110, bbox_inches='tight')
    plt.close(fig)
    atomic_write_bytes(Path(path), buffer.getvalue())


def plot_fitness(rows: list[dict], path: Path, title: str) -> None:
    """Best and mean fitness per generation; epoch re-tests as markers."""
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
    _save(fig, path)


def plot_boxes(returns: dict[str, list[float]], path: Path, title: str) -> None:
    """One box per genome of its per-episode returns."""
    fig, ax = plt.subplots(figsize=(max(4, 1.6 * len(returns)), 4))
    ax.boxplot(list(returns.values()))
    ax.set_xticks(range(1, len(returns) + 1), list(returns), rotation=15)
    ax.set_ylabel('episode return')
    ax.set_title(title)
    ax.grid(alpha=0.3, axis='y')
    _save(fig, path)
