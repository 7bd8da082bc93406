"""The report's page and its number formats (:mod:`lowg_evolution.study.report`).

A :class:`Page` collects the Markdown lines of report.md and the names of its figures;
each section of the report (claims, tables, time, provenance) writes into one. The
formats here are the report's: one decimal (``n/a`` for NaN), architectures and
algorithms in capitals, a table cell as the mean over seeds ``± the std across seeds``.
"""
from pathlib import Path
import re

import numpy as np

from lowg_evolution import optimizers
from lowg_evolution.study import stats
from lowg_snn_controller.policy import ARCHITECTURES

ACRONYMS = tuple(ARCHITECTURES) + optimizers.names()


class Page:
    """report.md's lines and figures, for the study directory ``out``."""

    def __init__(self, out: Path):
        self.out = Path(out)
        self.lines: list[str] = []
        self.figures: list[str] = []

    def md(self, *lines: str) -> None:
        self.lines.extend(lines)

    def table(self, header: list[str], rows: list[list[str]]) -> None:
        """A Markdown table and the blank line after it."""
        self.md('| ' + ' | '.join(header) + ' |', '|' + '---|' * len(header))
        for row in rows:
            self.md('| ' + ' | '.join(row) + ' |')
        self.md('')

    def figure(self, name: str) -> Path:
        """Where the figure ``name`` goes (beside report.md); it is listed as the page's."""
        self.figures.append(name)
        return self.out / name

    def text(self) -> str:
        return '\n'.join(self.lines).rstrip() + '\n'


def upper(text: str) -> str:
    """Architectures and algorithms in capitals (SNN, DE), everything else as it is."""
    return text.upper() if text in ACRONYMS else text


def display(key: str) -> str:
    """A configuration key ('moon-snn') as the report shows it ('moon - SNN')."""
    return ' - '.join(upper(part) for part in key.split('-'))


def slug(text: str) -> str:
    """``text`` as part of a figure's file name."""
    return re.sub(r'[^a-z0-9]+', '_', text.lower()).strip('_')


def number(value: float) -> str:
    return 'n/a' if value != value else f'{value:.1f}'


def duration(seconds: float) -> str:
    if seconds != seconds:
        return 'n/a'
    return f'{seconds:.1f} s' + (f' ({seconds / 3600:.2f} h)' if seconds >= 360 else '')


def one_paragraph(text) -> str:
    """A study file's (folded) text on one line."""
    return ' '.join(str(text).split())


def cell(runs: list, statistic: str, thesis=None) -> str:
    """The mean over seeds of each seed's statistic (± std across seeds), thesis beside."""
    values = [stats.summary(r.returns)[statistic] for r in runs if r.returns is not None]
    if not values:
        text = 'n/a'
    elif len(values) == 1:
        text = number(values[0])
    else:
        text = f'{number(float(np.mean(values)))} ± {number(float(np.std(values)))}'
    if thesis is not None:
        text += f' (thesis {thesis})'
    return text
