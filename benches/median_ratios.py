"""Read lines `... threads=T ... cost_ratio=R ...` on stdin; print the median ratio per thread count."""
import re
import statistics
import sys

by = {}
for line in sys.stdin:
    t = int(re.search(r"threads=(\d+)", line).group(1))
    by.setdefault(t, []).append(float(re.search(r"cost_ratio=([\d.]+)", line).group(1)))
for t, v in sorted(by.items()):
    print(f"median threads={t} rounds={len(v)} cost_ratio={statistics.median(v):.2f} (range {min(v):.2f}-{max(v):.2f})")
