#!/usr/bin/env bash
# Cost per particle-step of the α = 2 ellipsoid bed against the sphere bed, same protocol, same
# machine, back to back: settles scenarios/bench_spheres.ron and scenarios/bench_ellipsoids.ron
# once (cached in WORKDIR), imports each settled packing and times STEPS steps at 1 and 2 threads.
# ROUNDS rounds, each timing spheres then ellipsoids at 1 and then 2 threads (the two beds of a ratio
# run back to back, so a slow spell of the shared host hits both alike); the last lines give the
# median ratio of the rounds per thread count.
# Usage: benches/ellipsoids.sh [WORKDIR=out/bench_beds] [STEPS=2000] [ROUNDS=3]
set -euo pipefail
cd "$(dirname "$0")/.."
work=${1:-out/bench_beds} steps=${2:-2000} rounds=${3:-3}
cargo build --release -q
bin=${CARGO_TARGET_DIR:-target}/release/thermobed
for k in spheres ellipsoids; do
  if [ ! -s "$work/$k/packing.txt" ]; then
    "$bin" run "scenarios/bench_$k.ron" --out "$work/$k" --no-record | tail -1
  fi
  python3 benches/import_scenario.py "scenarios/bench_$k.ron" "$work/$k/packing.txt" "$work/imp_$k.ron"
done
ratios=()
for r in $(seq "$rounds"); do
  for t in 1 2; do
    s=$("$bin" bench "$work/imp_spheres.ron" --threads $t --steps "$steps" 2>/dev/null | tail -1 | sed 's/.*particle_steps_per_s=\([^ ]*\).*/\1/')
    e=$("$bin" bench "$work/imp_ellipsoids.ron" --threads $t --steps "$steps" 2>/dev/null | tail -1 | sed 's/.*particle_steps_per_s=\([^ ]*\).*/\1/')
    line=$(python3 -c "print(f'round={$r} threads={$t} spheres={float(\"$s\"):.4g} ellipsoids={float(\"$e\"):.4g} cost_ratio={float(\"$s\")/float(\"$e\"):.2f}')")
    echo "$line"
    ratios+=("$line")
  done
done
printf '%s\n' "${ratios[@]}" | python3 benches/median_ratios.py
