"""Process pools for independent jobs (figures, study runs): each job on a core of its own."""

from __future__ import annotations

import multiprocessing
from concurrent.futures import ProcessPoolExecutor


def process_pool(n: int) -> ProcessPoolExecutor:
    """A pool of n worker processes."""
    # fork: the workers inherit the imported modules (no second numpy / matplotlib / uvms._core start-up
    # per process)
    methods = multiprocessing.get_all_start_methods()
    ctx = multiprocessing.get_context("fork" if "fork" in methods else None)
    return ProcessPoolExecutor(max_workers=n, mp_context=ctx)
