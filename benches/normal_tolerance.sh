#!/usr/bin/env bash
# Speed against accuracy of the ellipsoid contact normal: the settled bench_ellipsoids bed (cached by
# benches/ellipsoids.sh in WORKDIR) imported with contact.normal_tolerance = each EPS, then
# 1. a `Run` of STEPS steps for the Newton steps per solve (results.json), and
# 2. `thermobed bench` of STEPS steps at THREADS threads for particle-steps per second.
# The normal is then within about EPS of the common normal, the gap within (R_i + R_j) EPS² of the
# separation (tests/normal_tolerance.rs checks that bound); 0 is the round-off criterion alone.
# Usage: benches/normal_tolerance.sh [WORKDIR=out/bench_beds] [STEPS=2000] [THREADS=1] [EPS list]
set -euo pipefail
cd "$(dirname "$0")/.."
work=${1:-out/bench_beds} steps=${2:-2000} threads=${3:-1}
shift $(( $# < 3 ? $# : 3 ))
eps_list=${*:-0 1e-8 1e-7 1e-6 1e-5 1e-4}
cargo build --release -q
bin=${CARGO_TARGET_DIR:-target}/release/thermobed
if [ ! -s "$work/imp_ellipsoids.ron" ]; then
  echo "no $work/imp_ellipsoids.ron: run benches/ellipsoids.sh $work first" >&2
  exit 1
fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
for eps in $eps_list; do
  python3 - "$work/imp_ellipsoids.ron" "$tmp/b.ron" "$tmp/r.ron" "$eps" "$steps" <<'PY'
import re, sys
src, bench, run, eps, steps = sys.argv[1:]
s = open(src).read()
s = re.sub(r'contact: \(', f'contact: (normal_tolerance: {eps}, ', s, count=1)
open(bench, "w").write(s)
open(run, "w").write(re.sub(r'(phases: \[Import\([^\]]*\))\]', rf'\1, Run(steps: {steps})]', s))
PY
  "$bin" run "$tmp/r.ron" --out "$tmp/out" --no-record --threads "$threads" >/dev/null 2>&1
  it=$(python3 -c "import json; print(round(json.load(open('$tmp/out/results.json'))['ellipsoid_contacts']['newton_iterations_per_solve'], 3))")
  ps=$("$bin" bench "$tmp/b.ron" --threads "$threads" --steps "$steps" 2>/dev/null | tail -1 | sed 's/.*particle_steps_per_s=\([^ ]*\).*/\1/')
  echo "normal_tolerance=$eps newton_steps_per_solve=$it particle_steps_per_s=$ps threads=$threads"
done
