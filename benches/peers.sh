#!/usr/bin/env bash
# Side-by-side speed benchmark: LIGGGHTS 3.8 (../shared/peers/liggghts/run.sh, installs the Debian
# package if missing) and thermobed on the same bed (scenarios/bench_spheres.ron), 1 and 2 workers,
# in one session on one machine. Prints a table of particle-steps per second and the ratios.
# Usage: benches/peers.sh [PEERS_DIR=../shared/peers] [STEPS=10000]
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
peers=${1:-$here/../shared/peers}
steps=${2:-10000}
work=$(mktemp -d)
cd "$here"
cargo build --release -q
bin=${CARGO_TARGET_DIR:-$here/target}/release/thermobed
declare -A rate
for r in 1 2; do
  line=$("$peers/liggghts/run.sh" "$r" "$work/liggghts$r" | tail -1)
  echo "$line"
  rate[liggghts$r]=$(sed -E 's/.*particle_steps_per_s=([^ ]+).*/\1/' <<<"$line")
done
# thermobed on its own settled bed, and on the bed LIGGGHTS settled (same geometry).
cat > "$work/import.ron" <<RON
Scenario(
    name: "bench_spheres_liggghts_bed",
    domain: (size: (0.04, 0.04, 0.06), periodic: (true, true), lid: true),
    materials: [(name: "glass", density: 2500.0, youngs_modulus: 5e7, poisson_ratio: 0.3)],
    contact: (damping: Restitution(0.3), friction: 0.5),
    time_step: Fixed(1e-5),
    phases: [Import(file: "$work/liggghts1/packing.dump", material: "glass")],
)
RON
for t in 1 2; do
  line=$("$bin" bench scenarios/bench_spheres.ron --threads "$t" --steps "$steps" 2>/dev/null | tail -1)
  echo "thermobed own bed: $line"
  rate[own$t]=$(sed -E 's/.*particle_steps_per_s=([^ ]+).*/\1/' <<<"$line")
  line=$("$bin" bench "$work/import.ron" --threads "$t" --steps "$steps" 2>/dev/null | tail -1)
  echo "thermobed LIGGGHTS bed: $line"
  rate[imp$t]=$(sed -E 's/.*particle_steps_per_s=([^ ]+).*/\1/' <<<"$line")
done
python3 - "${rate[liggghts1]}" "${rate[liggghts2]}" "${rate[own1]}" "${rate[own2]}" "${rate[imp1]}" "${rate[imp2]}" <<'PY'
import sys
l1, l2, o1, o2, i1, i2 = map(float, sys.argv[1:])
print("| workers | LIGGGHTS [M p-steps/s] | thermobed, own bed | ratio | thermobed, LIGGGHTS bed | ratio |")
print("|---|---|---|---|---|---|")
print(f"| 1 | {l1/1e6:.2f} | {o1/1e6:.2f} | {o1/l1:.2f} | {i1/1e6:.2f} | {i1/l1:.2f} |")
print(f"| 2 | {l2/1e6:.2f} | {o2/1e6:.2f} | {o2/l2:.2f} | {i2/1e6:.2f} | {i2/l2:.2f} |")
PY
echo "work folder: $work"
