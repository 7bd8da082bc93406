"""The report's "The thesis' claims, tested": each comparison of the study file, tested.

A comparison ``{by: arch, order: [snn, rnn, mlp], where: ..., per: algo}`` claims that the
runs matching ``where``, grouped by ``by``, rank in ``order`` (or, with ``expect:
no_difference``, do not differ), separately for each value of ``per``. It is tested with
Welch's t-test (:func:`lowg_evolution.study.stats.verdict`) twice: on the pooled final-test
episodes (the thesis' test, n = seeds x episodes) and, with two seeds or more per value,
across seeds (one value per seed, the mean of its final test).
"""
import numpy as np

from lowg_evolution.study import stats
from lowg_evolution.study.markdown import Page, upper


def write_verdicts(page: Page, runs: list, comparisons: list) -> None:
    """The claims section (nothing without comparisons), and whether the SNN leads."""
    if not comparisons:
        return
    page.md("## The thesis' claims, tested", '',
            f"Welch's t-test (scipy.stats.ttest_ind, equal_var=False, two-sided) on the "
            f'best individual\'s final-test returns; a claim "A > B" holds when A\'s '
            f'mean is higher with p < {stats.ALPHA}.', '')
    leaders = []
    for claim in comparisons:
        for line in claim_lines(claim, runs, leaders):
            page.md(line)
    page.md('')
    snn = [item for item in leaders if item[1] == 'SNN']
    if snn:
        page.md("**Is the spiking controller ahead of the others?** (the SNN's final test "
                'against each other architecture, Welch p < 0.05) '
                + '; '.join(f'{label}: {"yes" if ahead else "no"}'
                            for label, _, ahead in snn) + '.', '')


def claim_lines(claim: dict, runs: list, leaders: list) -> list[str]:
    """The report's lines for one comparison; appends (label, first name, leads) to
    ``leaders`` for each tested ordering of architectures."""
    by, order = claim['by'], [str(v) for v in claim['order']]
    expect = claim.get('expect', 'order')
    base = [r for r in runs if r.matches(claim.get('where'))]
    groups = {'': base}
    if claim.get('per'):
        groups = {}
        for run in base:
            groups.setdefault(str(run.labels.get(claim['per'])), []).append(run)
    lines = []
    for group, group_runs in groups.items():
        label = claim.get('label', '')
        if group:
            label = f'{label} with {upper(group)}'
        names = [upper(v) for v in order]
        claim_text = (' ~ '.join(names) + ' (no significant difference)'
                      if expect == 'no_difference' else ' > '.join(names))
        per_value = [[r for r in group_runs
                      if str(r.labels.get(by)) == v and r.returns is not None]
                     for v in order]
        if any(not v for v in per_value):
            missing = [n for n, v in zip(names, per_value) if not v]
            lines.append(f'- **{claim_text} on {label}**: not tested (no finished run of '
                         f'{", ".join(missing)})')
            continue
        pooled = [np.concatenate([r.returns for r in v]) for v in per_value]
        result = stats.verdict(names, pooled, expect)
        answer = 'yes' if result['holds'] else 'no'
        text = f'- **{claim_text} on {label}: {answer}** — ' + '; '.join(result['pairs'])
        if claim.get('thesis'):
            text += f' (thesis: {claim["thesis"]})'
        lines.append(text)
        if expect == 'order' and by == 'arch':
            leaders.append((label, names[0], result['leader']))
        if expect == 'order' and len(names) > 2:
            lines.append(f'  - {names[0]} ahead of every other: '
                         f'{"yes" if result["leader"] else "no"} ('
                         + '; '.join(result['leader_pairs']) + ')')
        seeds = [[float(r.returns.mean()) for r in v] for v in per_value]
        if all(len(s) >= 2 for s in seeds):
            across = stats.verdict(names, seeds, expect)
            lines.append(f'  - across seeds (one mean per seed, n = '
                         f'{", ".join(str(len(s)) for s in seeds)}): '
                         f'{"yes" if across["holds"] else "no"} — '
                         + '; '.join(across['pairs']))
    return lines
