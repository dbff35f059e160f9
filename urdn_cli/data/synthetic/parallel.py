"""Rendering on several cores: a frame's tiles are cut into strided parts, each cast and textured on its own thread.

The threads are Python threads. Torch releases the GIL inside its operators, so the parts run side by side.

The output does not depend on the thread count. Every ray's distance, primitive, normal and albedo
come from element-wise operations on that ray alone. The per-tile culling is conservative, so which
tiles share a part never changes a hit. A few whole-frame operations round by how an array is split:
the Lambert dot product, a BLAS matrix-vector product. They run once on the whole frame in the
calling thread, with one torch thread. ``tests/data/test_synth_threads.py`` checks it.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from typing import TypeVar

import torch

T = TypeVar("T")
A = TypeVar("A")

_POOLS: dict[tuple[str, int], ThreadPoolExecutor] = {}
_RENDER_THREADS: int | None = None
_HEAP_KEPT = False

#: glibc's ``mallopt`` parameters (malloc.h) and the values ``keep_heap`` sets: blocks up to 256 MiB come
#: from the heap, and up to 1 GiB of freed heap stays with the process
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
MMAP_THRESHOLD, TRIM_THRESHOLD = 256 << 20, 1 << 30


def keep_heap() -> bool:
    """Serve the renderer's large temporaries from glibc's heap instead of fresh ``mmap`` pages, once per process.

    A frame allocates hundreds of arrays of a few hundred KiB. Above glibc's default threshold each is a
    new mapping. Its pages fault in on first touch and go back to the OS when freed. That cost a third of
    a frame's CPU time, and serialised the render threads on the kernel's mapping lock. Output is
    unchanged: only where memory comes from changes. Returns whether the setting took. It is False where
    the C library has no ``mallopt``, as on macOS.
    """
    global _HEAP_KEPT
    if _HEAP_KEPT:
        return True
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        ok = bool(libc.mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD)) and bool(libc.mallopt(_M_TRIM_THRESHOLD,
                                                                                          TRIM_THRESHOLD))
    except (OSError, AttributeError):
        ok = False
    _HEAP_KEPT = True
    return ok


def set_render_threads(n: int | None) -> int | None:
    """The thread count renderers use when given none; None means torch's intra-op count. Returns the previous setting.

    ``synthesize`` sets it and keeps torch at one thread, so that no OpenMP team exists to spin.
    """
    global _RENDER_THREADS
    previous, _RENDER_THREADS = _RENDER_THREADS, (None if n is None else max(1, int(n)))
    return previous


def render_threads() -> int:
    """Threads for a render: ``set_render_threads``' count, else torch's intra-op count."""
    return _RENDER_THREADS or torch.get_num_threads()


def default_threads() -> int:
    """The cores this process may run on: its CPU affinity, where the OS reports one."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


@contextmanager
def torch_threads(n: int) -> Iterator[None]:
    """Torch's intra-op thread count set to ``n`` inside the block, restored after it."""
    old = torch.get_num_threads()
    if old != n:
        torch.set_num_threads(n)
    try:
        yield
    finally:
        if torch.get_num_threads() != old:
            torch.set_num_threads(old)


def strided_parts(n: int, parts: int, device: torch.device | str = "cpu") -> list[torch.Tensor]:
    """Indices ``0..n-1`` dealt into ``parts`` strided subsets. Empty subsets are left out.

    Neighbouring tiles cost alike, so the parts do too.
    """
    parts = max(1, min(int(parts), n))
    return [torch.arange(k, n, parts, device=device) for k in range(parts)]


def _pool(threads: int, kind: str) -> ThreadPoolExecutor:
    """The process's pool of ``threads`` workers for ``kind`` of work, each with one torch thread.

    OpenMP's thread count is per thread, so it is set once, in the worker. Frames and tile parts have
    pools of their own. So a frame's worker never waits on its own pool.
    """
    key = (kind, threads)
    pool = _POOLS.get(key)
    if pool is None:
        pool = _POOLS[key] = ThreadPoolExecutor(threads, thread_name_prefix=f"urdn-{kind}",
                                                initializer=torch.set_num_threads, initargs=(1,))
    return pool


def ahead(fn: Callable[[A], T], items: Iterable[A], threads: int | None = None) -> Iterator[T]:
    """``map(fn, items)`` in order, with up to ``threads`` items worked on at once on worker threads.

    ``threads`` defaults to ``render_threads()``. The caller consumes the results meanwhile: it writes a
    frame's files while the next frames render. ``fn`` runs each item whole on one thread, so its result
    is what a serial call gives. At one thread this is ``map`` itself.
    """
    threads = threads or render_threads()
    it = iter(items)
    if threads <= 1:
        yield from map(fn, it)
        return
    pool = _pool(threads, "frame")
    pending: deque = deque(pool.submit(fn, x) for _, x in zip(range(threads), it, strict=False))
    try:
        while pending:
            result = pending.popleft().result()
            for x in it:
                pending.append(pool.submit(fn, x))
                break
            yield result
    finally:
        for f in pending:
            f.cancel()


def run_parts(fn: Callable[[torch.Tensor], T], parts: Sequence[torch.Tensor], threads: int) -> list[T]:
    """``[fn(p) for p in parts]``, on up to ``threads`` threads, each with one torch thread."""
    if threads <= 1 or len(parts) <= 1:
        return [fn(p) for p in parts]
    return list(_pool(threads, "render").map(fn, parts))
