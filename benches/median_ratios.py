"""Read lines `... threads=T ... KEY=R ...` on stdin (KEY: the first argument, default cost_ratio);
print the median of R per thread count."""
import re
import statistics
import sys

key = sys.argv[1] if len(sys.argv) > 1 else "cost_ratio"
by = {}
for line in sys.stdin:
    t = int(re.search(r"threads=(\d+)", line).group(1))
    by.setdefault(t, []).append(float(re.search(key + r"=([\d.]+)", line).group(1)))
for t, v in sorted(by.items()):
    print(f"median threads={t} rounds={len(v)} {key}={statistics.median(v):.2f} (range {min(v):.2f}-{max(v):.2f})")
