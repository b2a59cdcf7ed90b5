#!/usr/bin/env bash
# Produces what tests/heat_peer.rs needs, when it is missing, in the peer cache
#   ${THERMOBED_PEER_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/thermobed-peers}:
#   liggghts/packing.dump  the LIGGGHTS-settled sphere packing (peers/liggghts/run.sh 1, a few minutes;
#                          installs the Debian package `liggghts` when missing)
#   lammps-venv/           LAMMPS from PyPI (created by peers/lammps/etc.sh itself)
#   lammps_etc.txt         LAMMPS's contact-only ETC of that packing (etc.sh PACKING 0.04 0.04 1.0 2)
# Peer scripts: ${THERMOBED_PEERS_DIR:-/work/shared/peers}. Idempotent; prints the seconds it took.
set -euo pipefail
peers=${THERMOBED_PEERS_DIR:-/work/shared/peers}
cache=${THERMOBED_PEER_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/thermobed-peers}
export LAMMPS_VENV=${LAMMPS_VENV:-$cache/lammps-venv}
start=$(date +%s)
mkdir -p "$cache/liggghts"
if [ ! -s "$cache/liggghts/packing.dump" ]; then
  rm -f "$cache/lammps_etc.txt"
  "$peers/liggghts/run.sh" 1 "$cache/liggghts" | tail -1
fi
if [ ! -s "$cache/lammps_etc.txt" ] || [ ! -x "$LAMMPS_VENV/bin/lmp" ]; then
  "$peers/lammps/etc.sh" "$cache/liggghts/packing.dump" 0.04 0.04 1.0 2 | tail -1 > "$cache/lammps_etc.txt.tmp"
  mv "$cache/lammps_etc.txt.tmp" "$cache/lammps_etc.txt"
fi
cat "$cache/lammps_etc.txt"
echo "peer_setup seconds=$(( $(date +%s) - start )) cache=$cache"
