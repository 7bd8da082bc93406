"""The thesis' statistics: final-test summaries and Welch's t-test on orderings (4.4, 4.5).

The thesis tests "the sets of 100 results ... in pairs with a t-Test" (Welch's, unequal
variances): here ``scipy.stats.ttest_ind(a, b, equal_var=False)``, two-sided. An ordering
claim ``A > B > C`` holds when every neighbouring pair holds: the first's mean above the
second's with p < ``ALPHA``. ``no_difference`` claims (Mars, Table 7: GA and DE "not
statistically different", p > 0.05) hold when p >= ``ALPHA``.
"""
import math

import numpy as np
from scipy import stats as scipy_stats

ALPHA = 0.05


def summary(values) -> dict:
    """median, mean, std (population std, as numpy's default and final.json) and n."""
    values = np.asarray(values, dtype=np.float64)
    if values.size == 0:
        return {'median': math.nan, 'mean': math.nan, 'std': math.nan, 'n': 0}
    return {'median': float(np.median(values)), 'mean': float(values.mean()),
            'std': float(values.std()), 'n': int(values.size)}


def welch(a, b) -> float:
    """Two-sided p-value of Welch's t-test between samples ``a`` and ``b`` (NaN when either
    has fewer than two values or both are constant)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.size < 2 or b.size < 2:
        return math.nan
    if np.ptp(a) == 0 and np.ptp(b) == 0:
        return 0.0 if a[0] != b[0] else 1.0
    return float(scipy_stats.ttest_ind(a, b, equal_var=False).pvalue)


def format_p(p: float) -> str:
    if p != p:
        return 'n/a'
    return f'{p:.2g}' if p >= 1e-3 else f'{p:.1e}'


def pair_holds(a, b, p: float, expect: str) -> bool:
    """Does ``a > b`` (or, for ``no_difference``, ``a ~ b``) hold at ``ALPHA``?"""
    if p != p:
        return False
    if expect == 'no_difference':
        return p >= ALPHA
    return float(np.mean(a)) > float(np.mean(b)) and p < ALPHA


def pair_words(name_a: str, name_b: str, a, b, p: float, expect: str) -> str:
    """One pair's outcome in words: 'SNN vs RNN: 512.1 > -80.3, p = 1e-30'."""
    mean_a, mean_b = float(np.mean(a)), float(np.mean(b))
    sign = '>' if mean_a > mean_b else '<' if mean_a < mean_b else '='
    text = f'{name_a} vs {name_b}: mean {mean_a:.1f} {sign} {mean_b:.1f}, p = {format_p(p)}'
    if pair_holds(a, b, p, expect):
        return text
    if p != p:
        return text + ' (too few values to test)'
    if expect == 'no_difference':
        return text + ' (significant difference)'
    return text + (' (reversed)' if sign == '<' and p < ALPHA else ' (not significant)')


def verdict(names: list[str], samples: list, expect: str = 'order') -> dict:
    """Test the claim ``names[0] > names[1] > ...`` (or all alike) on ``samples``.

    Returns ``holds`` (every neighbouring pair holds), ``pairs`` (words per neighbouring
    pair), ``leader`` (names[0] ahead of every other with p < ALPHA) and ``leader_pairs``.
    """
    pairs, holds = [], True
    for i in range(len(names) - 1):
        p = welch(samples[i], samples[i + 1])
        holds &= pair_holds(samples[i], samples[i + 1], p, expect)
        pairs.append(pair_words(names[i], names[i + 1], samples[i], samples[i + 1], p, expect))
    leader, leader_pairs = True, []
    for j in range(1, len(names)):
        p = welch(samples[0], samples[j])
        leader &= pair_holds(samples[0], samples[j], p, 'order')
        leader_pairs.append(f'{names[0]} vs {names[j]} p = {format_p(p)}')
    return {'holds': holds, 'pairs': pairs, 'leader': leader, 'leader_pairs': leader_pairs}
