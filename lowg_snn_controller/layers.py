"""Batched dense layers with batch-invariant rounding.

All architectures push their rows through :func:`linear`: ``x (P, E, K) @ W (P, K, N)``,
one weight matrix per individual ``p`` shared by its ``E`` episodes.

Batch invariance. NumPy hands every ``(E, K) @ (K, N)`` product to BLAS, and OpenBLAS
rounds a row differently depending on the number of rows ``M`` of the call: ``M == 1``
goes through gemv, and gemm picks different micro-kernels (with different summation
orders) for different ``M`` and edge tiles; measured on this machine, rows of
``(M, 70) @ (70, 35)`` change in the last bit for M = 1, 2, 3, 6, 7, ... versus M = 16.
For one fixed call shape, however, the result of a row does not depend on its position in
the block nor on the other rows (verified for every position of blocks of 2..32 rows, and
in the tests). So :func:`linear` only ever issues gemm calls of exactly
``GEMM_BLOCK_ROWS`` rows: the caller pads the episode axis to a multiple of the block
(:func:`padded_rows`) and ``x`` is viewed as ``(P, E / B, B, K)``. Row ``(p, e)`` therefore
gets the same bits whether it is computed alone (``P = E = 1``, padded to one block) or
inside ``P = 100, E = 15``. The guarantee holds within one process configuration (same
BLAS library, CPU kernel and thread count: ``BatchEvaluator`` runs BLAS on one thread);
it is not a cross-machine promise.
"""
from __future__ import annotations

import numpy as np

from . import dense_kernels

#: rows of every BLAS gemm call; 8 costs at most 7 padding rows (E = 15 -> 16, E = 1 -> 8)
GEMM_BLOCK_ROWS = 8


def padded_rows(episodes: int) -> int:
    """Smallest multiple of :data:`GEMM_BLOCK_ROWS` that holds ``episodes`` rows."""
    return -(-episodes // GEMM_BLOCK_ROWS) * GEMM_BLOCK_ROWS


def linear(x: np.ndarray, weight: np.ndarray, bias: np.ndarray | None = None, *,
           relu: bool = False) -> np.ndarray:
    """Per-individual affine map, batch invariant.

    Args:
        x: ``(P, E, K)`` float32 or float64, ``E`` a multiple of :data:`GEMM_BLOCK_ROWS`.
        weight: ``(P, K, N)`` of the same dtype, C-contiguous.
        bias: ``(P, 1, N)`` or ``(P, E, N)`` of the same dtype, or None.
        relu: apply the rectified linear unit after the bias.

    Returns:
        New ``(P, E, N)`` array ``x @ weight + bias`` (``np.maximum(.., 0)`` if ``relu``);
        the bias and the ReLU are one compiled pass (``dense_kernels.add_bias``) with
        NumPy's bits.

    """
    population, episodes, fan_in = x.shape
    if episodes % GEMM_BLOCK_ROWS:
        raise ValueError(
            f'linear: episode axis {episodes} is not a multiple of {GEMM_BLOCK_ROWS} '
            '(pad it with padded_rows)')
    blocks = np.ascontiguousarray(x).reshape(
        population, episodes // GEMM_BLOCK_ROWS, GEMM_BLOCK_ROWS, fan_in)
    out = np.matmul(blocks, weight[:, None, :, :]).reshape(population, episodes, -1)
    if bias is None:
        return relu_(out) if relu else out
    if not (bias.ndim == 3 and bias.shape[1] in (1, episodes)
            and bias.shape[::2] == out.shape[::2]):
        raise ValueError(f'linear: bias of shape {bias.shape}, expected '
                         f'({population}, 1 or {episodes}, {out.shape[2]})')
    dense_kernels.add_bias(out, np.ascontiguousarray(bias, dtype=out.dtype), relu)
    return out


def relu_(x: np.ndarray) -> np.ndarray:
    """Rectified linear unit, in place on ``x`` (pass only arrays you own)."""
    return np.maximum(x, 0.0, out=x)


def tanh_(x: np.ndarray) -> np.ndarray:
    """Hyperbolic tangent, in place on ``x`` (pass only arrays you own)."""
    return np.tanh(x, out=x)


def preprocessor(x: np.ndarray, params: dict, prefix: str = 'pre') -> np.ndarray:
    """MLP input preprocessor of the stratified networks (thesis 4.1, RNN and SNN).

    ``in -> 2 in (ReLU) -> in (tanh)`` with genome blocks ``<prefix>.hidden.weight``
    ``(in, 2 in)``, ``<prefix>.hidden.bias``, ``<prefix>.out.weight`` ``(2 in, in)``,
    ``<prefix>.out.bias``. ``x``: ``(P, E, in)``; returns ``(P, E, in)`` in ``[-1, 1]``.
    """
    hidden = linear(x, params[f'{prefix}.hidden.weight'], params[f'{prefix}.hidden.bias'],
                    relu=True)
    return tanh_(linear(hidden, params[f'{prefix}.out.weight'], params[f'{prefix}.out.bias']))


def spike_linear(spikes: list[np.ndarray], weight: np.ndarray) -> np.ndarray:
    """``concat(spikes) @ weight`` for binary spike inputs (thesis 2.3.1: punctual spikes).

    Args:
        spikes: bool arrays ``(P, E, K_i)``, concatenated along the last axis.
        weight: ``(P, sum K_i, N)`` float32 or float64 (the result's dtype).

    The current of a neuron is the sum of the weight rows of the inputs that spiked,
    added in input order (``dense_kernels.spike_sum``: only those rows are read; spike
    rates are a few percent, so this is several times faster than the dense product).
    Adding ``spike * row`` input by input gives the same bits (``1 * w`` and ``0 * w`` are
    exact, adding 0 changes nothing); a BLAS product would not: float32 gemm sums in
    another order. Batch invariant.
    """
    inputs = np.concatenate(spikes, axis=2, dtype=bool)
    population, episodes, fan_in = inputs.shape
    if weight.shape[:2] != (population, fan_in):
        raise ValueError(f'spike_linear: weight of shape {weight.shape}, expected '
                         f'({population}, {fan_in}, N)')
    out = np.empty((population, episodes, weight.shape[2]), dtype=weight.dtype)
    dense_kernels.spike_sum(inputs, np.ascontiguousarray(weight), out)
    return out
