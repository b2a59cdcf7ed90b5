#!/usr/bin/env bash
# Ellipsoid throughput of the working tree against an earlier version, side by side: builds BASE (a
# git revision) in a temporary worktree, and times the settled α = 2 bench bed of
# benches/ellipsoids.sh (run that first: it settles the bed into WORKDIR) with both binaries, at 1
# and 2 threads, in ROUNDS interleaved rounds (base then working tree, back to back). Prints each
# round's particle-steps/s and the speed-up (working tree / base), then the median per thread count.
# SCENARIO (default WORKDIR/imp_ellipsoids.ron) times another imported bed.
# Usage: benches/ellipsoids_vs.sh BASE [WORKDIR=out/bench_beds] [STEPS=2000] [ROUNDS=3]
# (BASE_TARGET_DIR, default CARGO_TARGET_DIR-base, for the base's build: the first one is a full build)
set -euo pipefail
cd "$(dirname "$0")/.."
base=${1:?usage: benches/ellipsoids_vs.sh BASE [WORKDIR] [STEPS] [ROUNDS]}
work_dir=${2:-out/bench_beds} steps=${3:-2000} rounds=${4:-3}
scenario=${SCENARIO:-$work_dir/imp_ellipsoids.ron}
[ -s "$scenario" ] || { echo "no $scenario: run benches/ellipsoids.sh $work_dir first" >&2; exit 1; }
tmp=$(mktemp -d)
trap 'git worktree remove --force "$tmp/base" >/dev/null 2>&1 || true; rm -rf "$tmp"' EXIT
source benches/build_versions.sh
build_versions "$base" "$tmp"
rate() { "$1" bench "$scenario" --threads "$2" --steps "$steps" 2>/dev/null | tail -1 | sed 's/.*particle_steps_per_s=\([^ ]*\).*/\1/'; }
lines=()
for r in $(seq "$rounds"); do
  for t in 1 2; do
    b=$(rate "$tmp/thermobed-base" $t)
    n=$(rate "$tmp/thermobed-new" $t)
    line=$(python3 -c "print(f'round={$r} threads={$t} base={float(\"$b\"):.4g} new={float(\"$n\"):.4g} speed_up={float(\"$n\")/float(\"$b\"):.2f}')")
    echo "$line"
    lines+=("$line")
  done
done
printf '%s\n' "${lines[@]}" | python3 benches/median_ratios.py speed_up
