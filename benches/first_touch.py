#!/usr/bin/env python3
"""Seconds per GiB of memory touched for the first time (and again), in 4 KiB and in huge pages.

A process's fresh anonymous pages are zeroed by the kernel on their first touch; on a virtual
machine whose host backs the guest's memory lazily this costs far more than on bare metal. A run
that touches its peak memory once pays at least this much per GiB of it. Usage:
  python3 benches/first_touch.py [GiB=1] [ROUNDS=3]
"""
import mmap
import sys
import time

gib = float(sys.argv[1]) if len(sys.argv) > 1 else 1.0
rounds = int(sys.argv[2]) if len(sys.argv) > 2 else 3
size = int(gib * (1 << 30)) // 4096 * 4096
print(f"{'pages':<8} {'round':>5} {'first touch s/GiB':>18} {'second touch s/GiB':>19}")
for r in range(rounds):
    for huge in (False, True):
        m = mmap.mmap(-1, size)
        if huge and hasattr(m, 'madvise') and hasattr(mmap, 'MADV_HUGEPAGE'):
            m.madvise(mmap.MADV_HUGEPAGE)
        times = []
        for value in (1, 2):
            t = time.perf_counter()
            for i in range(0, size, 4096):
                m[i] = value
            times.append((time.perf_counter() - t) * (1 << 30) / size)
        m.close()
        print(f"{'huge' if huge else '4 KiB':<8} {r + 1:>5} {times[0]:>18.3f} {times[1]:>19.3f}")
