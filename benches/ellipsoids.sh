#!/usr/bin/env bash
# Cost per particle-step of the α = 2 ellipsoid bed against the sphere bed, same protocol, same
# machine, back to back: settles scenarios/bench_spheres.ron and scenarios/bench_ellipsoids.ron
# once (cached in WORKDIR), imports each settled packing and times STEPS steps at 1 and 2 threads.
# Usage: benches/ellipsoids.sh [WORKDIR=out/bench_beds] [STEPS=2000]
set -euo pipefail
cd "$(dirname "$0")/.."
work=${1:-out/bench_beds} steps=${2:-2000}
cargo build --release -q
bin=${CARGO_TARGET_DIR:-target}/release/thermobed
for k in spheres ellipsoids; do
  if [ ! -s "$work/$k/packing.txt" ]; then
    "$bin" run "scenarios/bench_$k.ron" --out "$work/$k" --no-record | tail -1
  fi
  python3 - "scenarios/bench_$k.ron" "$work/$k/packing.txt" "$work/imp_$k.ron" <<'PY'
import re, sys, os
src, packing, out = sys.argv[1:]
s = open(src).read()
s = re.sub(r'phases: \[.*?\n    \],', f'phases: [Import(file: "{os.path.abspath(packing)}", material: "glass")],', s, flags=re.S)
open(out, "w").write(s)
PY
done
for t in 1 2; do
  s=$("$bin" bench "$work/imp_spheres.ron" --threads $t --steps "$steps" 2>/dev/null | tail -1 | sed 's/.*particle_steps_per_s=\([^ ]*\).*/\1/')
  e=$("$bin" bench "$work/imp_ellipsoids.ron" --threads $t --steps "$steps" 2>/dev/null | tail -1 | sed 's/.*particle_steps_per_s=\([^ ]*\).*/\1/')
  python3 -c "print(f'threads={$t} spheres={float(\"$s\"):.4g} ellipsoids={float(\"$e\"):.4g} cost_ratio={float(\"$s\")/float(\"$e\"):.2f}')"
done
