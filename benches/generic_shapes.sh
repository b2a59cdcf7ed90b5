#!/usr/bin/env bash
# Cost of the generic convex-shape contact path against the specialised ellipsoid path, on the same
# settled bed: the α = 2 bench bed of benches/ellipsoids.sh (settled once, cached in WORKDIR), and
# the same packing with a superellipsoid exponent column p = 2.001 (a shape within round-off of
# the ellipsoid that every pair takes through `convex_contact`). Times STEPS steps of each at 1 and
# 2 threads, ROUNDS rounds back to back, and prints the median cost ratio per thread count.
# Usage: benches/generic_shapes.sh [WORKDIR=out/bench_beds] [STEPS=300] [ROUNDS=3]
set -euo pipefail
cd "$(dirname "$0")/.."
work=${1:-out/bench_beds} steps=${2:-300} rounds=${3:-3}
cargo build --release -q
bin=${CARGO_TARGET_DIR:-target}/release/thermobed
if [ ! -s "$work/ellipsoids/packing.txt" ]; then
  "$bin" run scenarios/bench_ellipsoids.ron --out "$work/ellipsoids" --no-record | tail -1
fi
mkdir -p "$work/superellipsoids"
awk 'BEGIN { print "id x y z a b c qw qx qy qz p" } /^#/ { next } NF == 11 { print $0 " 2.001" }' \
  "$work/ellipsoids/packing.txt" > "$work/superellipsoids/packing.txt"
for k in ellipsoids superellipsoids; do
  python3 benches/import_scenario.py scenarios/bench_ellipsoids.ron "$work/$k/packing.txt" "$work/imp_$k.ron"
done
lines=()
for r in $(seq "$rounds"); do
  for t in 1 2; do
    e=$("$bin" bench "$work/imp_ellipsoids.ron" --threads $t --steps "$steps" 2>/dev/null | tail -1 | sed 's/.*particle_steps_per_s=\([^ ]*\).*/\1/')
    g=$("$bin" bench "$work/imp_superellipsoids.ron" --threads $t --steps "$steps" 2>/dev/null | tail -1 | sed 's/.*particle_steps_per_s=\([^ ]*\).*/\1/')
    line=$(python3 -c "print(f'round={$r} threads={$t} ellipsoid_path={float(\"$e\"):.4g} generic_path={float(\"$g\"):.4g} cost_ratio={float(\"$e\")/float(\"$g\"):.2f}')")
    echo "$line"
    lines+=("$line")
  done
done
printf '%s\n' "${lines[@]}" | python3 benches/median_ratios.py
