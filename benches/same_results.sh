#!/usr/bin/env bash
# Do two versions of thermobed give the same beds and the same ETC? Builds BASE (a git revision) in
# a temporary worktree and the working tree as it is, runs each shipped scenario named (default:
# the quickstart and the oblate example) with both, without recording, and compares results.json:
# packing fraction, coordination number, steps, every packing statistic, the ETC (mid-plane, bulk,
# hot layer) and every path share. Prints the largest relative difference of each and exits 1 if
# one exceeds TOL (default 1e-12: round-off).
# Usage: benches/same_results.sh BASE [SCENARIO...]   (TOL=1e-12 THREADS=2 in the environment;
# BASE_TARGET_DIR, default CARGO_TARGET_DIR-base, for the base's build: the first one is a full build)
set -euo pipefail
cd "$(dirname "$0")/.."
base=${1:?usage: benches/same_results.sh BASE [SCENARIO...]}
shift
scenarios=("$@")
[ ${#scenarios[@]} -eq 0 ] && scenarios=(scenarios/quickstart.ron scenarios/example_oblate_nitrogen.ron)
tol=${TOL:-1e-12} threads=${THREADS:-2}
work=$(mktemp -d)
trap 'git worktree remove --force "$work/base" >/dev/null 2>&1 || true; rm -rf "$work"' EXIT
source benches/build_versions.sh
build_versions "$base" "$work"
if cmp -s "$work/thermobed-base" "$work/thermobed-new" && ! git diff --quiet "$base" -- src systems record Cargo.toml Cargo.lock; then
  echo "the two builds are the same binary although the sources differ: not a comparison" >&2
  exit 2
fi
status=0
for s in "${scenarios[@]}"; do
  name=$(basename "$s" .ron)
  for v in base new; do
    "$work/thermobed-$v" run "$s" --out "$work/$v-$name" --no-record --threads "$threads" > /dev/null 2>&1 \
      || { echo "$name: the $v version failed"; status=1; continue 2; }
  done
  python3 - "$work/base-$name/results.json" "$work/new-$name/results.json" "$name" "$tol" <<'PY' || status=1
import json, sys
a, b = json.load(open(sys.argv[1])), json.load(open(sys.argv[2]))
name, tol = sys.argv[3], float(sys.argv[4])
keys = ['packing_fraction', 'coordination_number', 'steps', 'etc_w_per_m_k', 'etc_gradient_w_per_m_k']
pairs = [(k, a.get(k), b.get(k)) for k in keys]
pairs += [('packing.' + k, v, b.get('packing', {}).get(k)) for k, v in a.get('packing', {}).items()]
pairs += [('thermal.etc_hot_layer_w_per_m_k', a.get('thermal', {}).get('etc_hot_layer_w_per_m_k'),
           b.get('thermal', {}).get('etc_hot_layer_w_per_m_k'))]
pairs += [('path_fractions.' + k, v, b.get('path_fractions', {}).get(k)) for k, v in a.get('path_fractions', {}).items()]
worst, bad = 0.0, []
for k, x, y in pairs:
    if not isinstance(x, (int, float)) or isinstance(x, bool):
        if x != y:
            bad.append(f'{k}: {x} against {y}')
        continue
    if not isinstance(y, (int, float)):
        bad.append(f'{k}: {x} against {y}')
        continue
    d = abs(x - y) / max(abs(x), abs(y), 1e-300) if x != y else 0.0
    worst = max(worst, d)
    if d > tol:
        bad.append(f'{k}: {x!r} against {y!r} (relative {d:.2e})')
print(f'{name}: {len(pairs)} values, largest relative difference {worst:.2e}'
      + (f', phi {a.get("packing_fraction"):.6f}, ETC {a.get("etc_w_per_m_k")}' if a.get('etc_w_per_m_k') else ''))
for line in bad:
    print('  differs: ' + line)
sys.exit(1 if bad else 0)
PY
done
exit $status
