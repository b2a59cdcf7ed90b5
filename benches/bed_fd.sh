#!/usr/bin/env bash
# The gas-gap pair models against the exact conduction of the same poured bed.
#
# Pours the bed of scenarios/validation/zbs_reference.ron (benches/bed_fd/pour.ron), reduces every
# radius so that no pair overlaps (point contacts), runs thermobed's pair models on it (the default
# shared prism, the cone's tubes, the prism without sharing)
# (benches/bed_fd/network.ron: k_f = 1, k_s = κ, no radiation, no temperature jump) and solves the
# same bed by finite volumes at N cells per diameter (benches/bed_fd.py), then prints the exact
# k_e/k_f on each grid beside the models' (the ratios against the finest grid; above κ ≈ 25 the
# finite-volume value still falls with refinement at these grids, so there it is an upper bound).
#
#   benches/bed_fd.sh                 # N = 24,32: about 25 minutes on 2 cores
#   N=16,24 benches/bed_fd.sh         # a quicker, coarser look
#   REUSE_EXACT=1 benches/bed_fd.sh   # keep $OUT/exact.csv from an earlier run (same bed, same N)
#
# Needs python3 with numpy, scipy and pyamg (PYTHON=/path/to/python to choose one).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
OUT=${OUT:-out/bed_fd}
N=${N:-24,32}
KAPPA=1,4.75,10,27.9,38,40.4,54.5,100
mkdir -p "$OUT"
cargo build --release --quiet
BIN=${CARGO_TARGET_DIR:-target}/release/thermobed
"$BIN" run benches/bed_fd/pour.ron --out "$OUT/pour"
"$PY" benches/bed_fd.py "$OUT/pour/packing.txt" --box 0.006 --point-contacts "$OUT/points.txt"
cp benches/bed_fd/network.ron "$OUT/network.ron"
"$BIN" run "$OUT/network.ron" --out "$OUT/network" --no-record
if [[ -n "${REUSE_EXACT:-}" && -s "$OUT/exact.csv" ]]; then
    echo "reusing $OUT/exact.csv"
else
    "$PY" benches/bed_fd.py "$OUT/points.txt" --box 0.006 --slab 0.004 0.0105 --n "$N" --kappa "$KAPPA" \
        --csv "$OUT/exact.csv"
fi
"$PY" - "$OUT" <<'PYEOF'
import csv, sys
out = sys.argv[1]
exact = {}
for r in csv.DictReader(open(f"{out}/exact.csv")):
    exact.setdefault(float(r["kappa"]), []).append((int(r["n_per_d"]), float(r["k_e_gradient"])))
net = {}
for r in csv.DictReader(open(f"{out}/network/sweep.csv")):
    k = float(r["materials[0].conductivity"].strip("Some()"))
    net[k] = [float(r[c]) for c in ("etc_gradient_w_per_m_k", "variants.cone_etc_gradient_w_per_m_k",
                                    "variants.unshared_etc_gradient_w_per_m_k")]
print()
print("kappa | exact k_e/k_f by grid (N: value) | prism (default) | /finest | cone | /finest | unshared prism | /finest")
print("---|---|---|---|---|---|---|---")
for k in sorted(exact):
    rows = sorted(exact[k])
    ex = rows[-1][1]
    grid = ", ".join(f"{n}: {v:.3f}" for n, v in rows)
    print(f"{k:g} | {grid} | " + " | ".join(f"{m:.3f} | {m / ex:.3f}" for m in net[k]))
PYEOF
