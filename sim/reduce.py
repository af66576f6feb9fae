"""Deterministic reductions. Float atomics on Taichi's CPU backend sum in thread-arrival order,
so sums are done in fixed blocks: a parallel loop over blocks, each summed serially in index
order, then one serial pass over the block partials. The block size depends only on the array
length, so results are bit-identical for any thread count."""
import taichi as ti

BLOCK = 256


def n_blocks(n: int) -> int:
    return max(1, (int(n) + BLOCK - 1) // BLOCK)


@ti.func
def block_bounds(b, n):
    lo = b * BLOCK
    return lo, ti.min(lo + BLOCK, n)


@ti.func
def serial_sum(partial: ti.template(), nb):
    """Sum partial[0:nb] in index order (serialised even when it lands at kernel top level), in
    the field's own type: counts in an integer field stay exact."""
    s = ti.cast(0, partial.dtype)
    ti.loop_config(serialize=True)
    for b in range(nb):
        s += partial[b]
    return s


@ti.func
def serial_max(partial: ti.template(), nb):
    s = 0.0
    ti.loop_config(serialize=True)
    for b in range(nb):
        s = ti.max(s, partial[b])
    return s


@ti.func
def serial_min(partial: ti.template(), nb, start):
    """min(start, partial[0:nb])."""
    s = start
    ti.loop_config(serialize=True)
    for b in range(nb):
        s = ti.min(s, partial[b])
    return s
