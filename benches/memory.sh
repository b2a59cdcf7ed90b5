#!/usr/bin/env bash
# Memory per particle as the slope of resident memory against bed size, so that the fixed cost of
# the process (code pages, libraries, thread stacks, allocator set-up: about 5 MB before any bed)
# is not spread over the particles. Settles scenarios/bench_KIND.ron once (cached in WORKDIR, the
# same cache as benches/ellipsoids.sh), tiles the settled bed 1×1 and 2×2 in the periodic x and y
# directions (the same packing, so the same contacts per particle), and runs `thermobed bench` on
# each. Prints the peak resident memory of each run (the whole run, and the timed steps alone) and
# the slopes (B per particle) between the two sizes.
# Usage: benches/memory.sh [WORKDIR=out/bench_beds] [STEPS=2000] [THREADS=1] [KIND=spheres|ellipsoids]
set -euo pipefail
cd "$(dirname "$0")/.."
work=${1:-out/bench_beds} steps=${2:-2000} threads=${3:-1} kind=${4:-spheres} source=${5:-import}
cargo build --release -q
bin=${CARGO_TARGET_DIR:-target}/release/thermobed
mkdir -p "$work"
if [ "$source" = import ] && [ ! -s "$work/$kind/packing.txt" ]; then
  "$bin" run "scenarios/bench_$kind.ron" --out "$work/$kind" --no-record | tail -1
fi
for k in 1 2; do
  python3 - "scenarios/bench_$kind.ron" "$work/$kind/packing.txt" "$work/tile${k}_$kind" "$k" "$source" <<'PY'
import os, re, sys
src, packing, out, k, source = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]), sys.argv[5]
s = open(src).read()
m = re.search(r'size: \(([^,]+), ([^,]+), ([^)]+)\)', s)
lx, ly = float(m.group(1)), float(m.group(2))
if source == 'pour':
    s = s[:m.start()] + 'size: (%r, %r, %s)' % (k * lx, k * ly, m.group(3)) + s[m.end():]
    s = re.sub(r'count: (\d+)', lambda c: 'count: %d' % (k * k * int(c.group(1))), s)
    open(out + '.ron', 'w').write(s)
    sys.exit(0)
rows = [l.split() for l in open(packing) if l.strip() and not l.startswith('#')]
with open(out + '.txt', 'w') as f:
    f.write('# tiled %dx%d from %s\n' % (k, k, packing))
    n = 0
    for a in range(k):
        for b in range(k):
            for r in rows:
                n += 1
                x, y = float(r[1]) + a * lx, float(r[2]) + b * ly
                f.write(' '.join([str(n), repr(x), repr(y)] + r[3:]) + '\n')
s = s[:m.start()] + 'size: (%r, %r, %s)' % (k * lx, k * ly, m.group(3)) + s[m.end():]
s = re.sub(r'phases: \[.*?\n    \],', f'phases: [Import(file: "{os.path.abspath(out)}.txt", material: "glass")],', s, flags=re.S)
open(out + '.ron', 'w').write(s)
PY
done
declare -A peak tpeak parts
for k in 1 2; do
  out=$("$bin" bench "$work/tile${k}_$kind.ron" --threads "$threads" --steps "$steps" 2>&1)
  last=$(echo "$out" | tail -1)
  parts[$k]=$(echo "$last" | sed 's/.*particles=\([0-9]*\).*/\1/')
  peak[$k]=$(echo "$last" | sed 's/.*peak_rss_bytes=\([0-9]*\).*/\1/')
  tpeak[$k]=$(echo "$out" | grep -o 'peak_rss_timing_bytes=[0-9]*' | cut -d= -f2)
  echo "tile ${k}x${k}: $(echo "$out" | grep -o 'settled_bytes_per_particle=[0-9]*\|timing_peak_anon_bytes_per_particle=[0-9]*' | tr '\n' ' ')"
  echo "  $last"
done
python3 -c "
n1, n2 = ${parts[1]}, ${parts[2]}
p1, p2, t1, t2 = ${peak[1]}, ${peak[2]}, ${tpeak[1]}, ${tpeak[2]}
print(f'kind=$kind threads=$threads particles={n1},{n2} peak_rss_bytes={p1},{p2} '
      f'peak_rss_slope_bytes_per_particle={(p2 - p1) / (n2 - n1):.0f} '
      f'timing_peak_rss_slope_bytes_per_particle={(t2 - t1) / (n2 - n1):.0f} '
      f'fixed_bytes={p1 - (p2 - p1) / (n2 - n1) * n1:.0f}')
"
