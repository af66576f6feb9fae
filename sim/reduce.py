"""Deterministic reductions. Float atomics on Taichi's CPU backend sum in thread-arrival order,
so sums are done in fixed blocks: a parallel loop over blocks, each summed serially in index
order, then one serial pass over the block partials. The block size depends only on the array
length, so results are bit-identical for any thread count. Integer prefix sums and row sorts are
exact in any order; they are blocked the same way for parallelism."""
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


@ti.func
def exclusive_scan(count: ti.template(), offset: ti.template(), n, partial: ti.template()):
    """offset[i] = count[0] + ... + count[i - 1] for i = 0..n (integers: exact in any order; the
    blocks make it parallel). Call it at kernel top level; partial holds n // BLOCK + 1 entries."""
    # Blelloch 1990, Prefix Sums and Their Applications: block sums, a scan of them, block scans
    nb = (n + BLOCK - 1) // BLOCK
    for blk in range(nb):
        lo, hi = block_bounds(blk, n)
        s = 0
        for i in range(lo, hi):
            s += count[i]
        partial[blk] = s
    total = 0
    ti.loop_config(serialize=True)
    for blk in range(nb):
        s = partial[blk]
        partial[blk] = total
        total += s
    for blk in range(nb):
        lo, hi = block_bounds(blk, n)
        s = partial[blk]
        for i in range(lo, hi):
            offset[i] = s
            s += count[i]
    offset[n] = total


@ti.func
def sort_rows(offset: ti.template(), items: ti.template(), n):
    """Each row items[offset[r]:offset[r + 1]], r < n, in ascending order (rows are short: an
    insertion sort, one thread per row)."""
    for r in range(n):
        lo, hi = offset[r], offset[r + 1]
        for j in range(lo + 1, hi):
            item = items[j]
            k = j - 1
            while k >= lo:
                if items[k] <= item:
                    break
                items[k + 1] = items[k]
                k -= 1
            items[k + 1] = item
