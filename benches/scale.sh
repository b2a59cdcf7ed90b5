#!/usr/bin/env bash
# Scaling to a million particles. Settles scenarios/bench_spheres.ron once (cached in WORKDIR, the
# same cache as benches/memory.sh and benches/ellipsoids.sh), tiles the settled bed k×k in the
# periodic x and y directions (the same packing, so the same contacts per particle; 6.7 k, 107 k and
# 965 k particles for k = 1, 4, 12) and prints for each tiling:
#   - the mechanics: particle-steps per second of `thermobed bench` (STEPS timed steps) and the
#     cost per particle-step relative to the 1×1 bed;
#   - the steady ETC end to end (`thermobed run` of Import + Thermal, no recording: reading the
#     packing, the contact list, the links, the solve), contact conduction only and contact + gas
#     gap: its wall time and peak resident memory, and that memory per particle.
# Usage: benches/scale.sh [WORKDIR=out/bench_beds] [STEPS=300] [THREADS=2] [TILES="1 4 12"]
set -euo pipefail
cd "$(dirname "$0")/.."
work=${1:-out/bench_beds} steps=${2:-300} threads=${3:-2} tiles=${4:-"1 4 12"}
cargo build --release -q
bin=${CARGO_TARGET_DIR:-target}/release/thermobed
mkdir -p "$work"
if [ ! -s "$work/spheres/packing.txt" ]; then
  "$bin" run scenarios/bench_spheres.ron --out "$work/spheres" --no-record | tail -1
fi
printf '%-6s %9s %22s %12s | %-9s %10s %12s %14s\n' tile particles particle_steps_per_s cost_vs_1x1 etc_paths wall_s peak_rss_MB bytes_per_particle
base=
for k in $tiles; do
  python3 - scenarios/bench_spheres.ron "$work/spheres/packing.txt" "$work/scale${k}" "$k" <<'PY'
import os, re, sys
src, packing, out, k = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
s = open(src).read()
m = re.search(r'size: \(([^,]+), ([^,]+), ([^)]+)\)', s)
lx, ly = float(m.group(1)), float(m.group(2))
if not os.path.exists(out + '.txt'):
    rows = [l.split() for l in open(packing) if l.strip() and not l.startswith('#')]
    with open(out + '.txt.tmp', 'w') as f:
        f.write('# tiled %dx%d from %s\n' % (k, k, packing))
        n = 0
        for a in range(k):
            for b in range(k):
                for r in rows:
                    n += 1
                    f.write(' '.join([str(n), repr(float(r[1]) + a * lx), repr(float(r[2]) + b * ly)] + r[3:]) + '\n')
    os.replace(out + '.txt.tmp', out + '.txt')
s = s[:m.start()] + 'size: (%r, %r, %s)' % (k * lx, k * ly, m.group(3)) + s[m.end():]
imp = f'Import(file: "{os.path.abspath(out)}.txt", material: "glass")'
mech = re.sub(r'phases: \[.*?\n    \],', f'phases: [{imp}],', s, flags=re.S)
open(out + '_mech.ron', 'w').write(mech)
mat = '(name: "glass", density: 2500.0, youngs_modulus: 5e7, poisson_ratio: 0.3, conductivity: Some(1.0))'
base = re.sub(r'\(name: "glass"[^)]*\)', mat, s)
for name, heat in [('contact', 'gas_gap: None, radiation: None'), ('contact_gas', 'radiation: None')]:
    t = re.sub(r'phases: \[.*?\n    \],', f'heat: Some((gas: "air", {heat})),\n    phases: [{imp}, Thermal(hot: 310.0, cold: 300.0, layers: 2.0)],', base, flags=re.S)
    open(f'{out}_{name}.ron', 'w').write(t)
PY
  line=$("$bin" bench "$work/scale${k}_mech.ron" --threads "$threads" --steps "$steps" 2>&1 | tail -1)
  n=$(echo "$line" | sed 's/.*particles=\([0-9]*\).*/\1/')
  pss=$(echo "$line" | sed 's/.*particle_steps_per_s=\([0-9.e+]*\).*/\1/')
  [ -z "$base" ] && base=$pss
  cost=$(python3 -c "print(f'{$base / $pss:.2f}')")
  for paths in contact contact_gas; do
    /usr/bin/time -f '%e %M' -o "$work/scale${k}_$paths.time" \
      "$bin" run "$work/scale${k}_$paths.ron" --out "$work/scale${k}_$paths" --no-record --threads "$threads" > /dev/null 2>&1
    read -r wall rss_kb < "$work/scale${k}_$paths.time"
    printf '%-6s %9s %22s %12s | %-9s %10s %12.0f %14.0f\n' "${k}x${k}" "$n" "$pss" "$cost" "$paths" "$wall" \
      "$(python3 -c "print($rss_kb / 1024)")" "$(python3 -c "print($rss_kb * 1024 / $n)")"
  done
done
