"""Flat genome layout: named blocks of one float64 vector (direct encoding, thesis 3).

Every parameter of a network is one gene (1-1 direct encoding, thesis chapter 3). A
:class:`GenomeLayout` is an ordered list of :class:`GeneBlock` (name, shape, how to
initialise it, optional bounds); block ``i`` occupies ``slices[name]`` of the genome, the
blocks are contiguous, in order, and cover the genome exactly. Weight matrices are stored
row-major with shape ``(fan_in, fan_out)``.

Initialisation (:meth:`GenomeLayout.init_genomes`): weights ``N(0, (scale/sqrt(fan_in))^2)``,
biases ``N(0, bias_std^2)``, bounded parameters uniform in their init range. Bounded blocks
(neuron parameters, output gains) are clipped to their bounds by :meth:`GenomeLayout.unpack`,
so any real-valued genome (after any mutation) decodes to a sane network.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np


@dataclass(frozen=True)
class GeneBlock:
    """One named block of genes.

    Attributes:
        name: dotted name, e.g. ``'l2.weight'``.
        shape: shape of the decoded array (without the population axis).
        init: ``('normal', std)`` or ``('uniform', low, high)``.
        bounds: ``(low, high)`` the genes are clipped to on unpack, or None (unbounded).

    """

    name: str
    shape: tuple[int, ...]
    init: tuple
    bounds: tuple[float, float] | None = None

    @property
    def size(self) -> int:
        return math.prod(self.shape)


def weight_block(name: str, fan_in: int, fan_out: int, scale: float) -> GeneBlock:
    """Dense weight matrix ``(fan_in, fan_out)``, init ``N(0, (scale / sqrt(fan_in))^2)``."""
    return GeneBlock(name, (fan_in, fan_out), ('normal', scale / math.sqrt(fan_in)))


def bias_block(name: str, size: int, std: float) -> GeneBlock:
    """Bias vector ``(size,)``, init ``N(0, std^2)``."""
    return GeneBlock(name, (size,), ('normal', std))


class GenomeLayout:
    """Ordered gene blocks of one architecture; ``size`` and ``slices`` are pure functions
    of the blocks."""

    def __init__(self, blocks: list[GeneBlock]):
        names = [block.name for block in blocks]
        if len(set(names)) != len(names):
            raise ValueError(f'duplicate gene block names in {names}')
        self.blocks = tuple(blocks)
        self.slices: dict[str, slice] = {}
        start = 0
        for block in blocks:
            self.slices[block.name] = slice(start, start + block.size)
            start += block.size
        self.size = start

    def init_genomes(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``(n, size)`` float64 initial genomes drawn from ``rng`` (block by block)."""
        if not isinstance(rng, np.random.Generator):
            raise TypeError('init_genomes: rng must be a numpy.random.Generator')
        genomes = np.empty((int(n), self.size), dtype=np.float64)
        for block in self.blocks:
            kind = block.init[0]
            shape = (int(n), block.size)
            if kind == 'normal':
                values = rng.normal(0.0, block.init[1], size=shape)
            elif kind == 'uniform':
                values = rng.uniform(block.init[1], block.init[2], size=shape)
            else:
                raise ValueError(f'{block.name}: unknown init {block.init!r}')
            genomes[:, self.slices[block.name]] = values
        return genomes

    def unpack(self, genomes: np.ndarray) -> dict[str, np.ndarray]:
        """Decode ``(P, size)`` genomes into name -> C-contiguous ``(P, *shape)`` arrays.

        Bounded blocks are clipped to their bounds. Raises ValueError on a wrong shape or
        non-finite genes. The input is not modified (every block is copied).
        """
        genomes = np.asarray(genomes, dtype=np.float64)
        if genomes.ndim != 2 or genomes.shape[1] != self.size:
            raise ValueError(
                f'genomes: expected shape (P, {self.size}), got {genomes.shape}')
        if not np.isfinite(genomes).all():
            raise ValueError('genomes: non-finite genes (NaN or inf)')
        population = genomes.shape[0]
        arrays = {}
        for block in self.blocks:
            values = genomes[:, self.slices[block.name]].reshape((population,) + block.shape)
            if block.bounds is not None:
                values = np.clip(values, *block.bounds)
            arrays[block.name] = np.ascontiguousarray(values, dtype=np.float64).copy()
        return arrays
