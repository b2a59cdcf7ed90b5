#!/usr/bin/env bash
# Installs the rerun CLI (PyPI `rerun-sdk`, pinned to the Rust crate's version) into a cached venv
# and prints the path of its `rerun` executable on stdout (everything else goes to stderr).
# The venv is reused when it already holds the right version.
# Usage: THERMOBED_RERUN="$(bash .ci/rerun-cli.sh)"
set -euo pipefail
version="0.36.3"
venv="${THERMOBED_RERUN_VENV:-${XDG_CACHE_HOME:-$HOME/.cache}/thermobed-rerun-venv}"
bin="$venv/bin/rerun"
have=""
if [ -x "$bin" ] && [ -x "$venv/bin/python" ]; then
    have="$("$venv/bin/python" -c 'import importlib.metadata as m; print(m.version("rerun-sdk"))' 2>/dev/null || true)"
fi
if [ "$have" != "$version" ]; then
    echo "rerun-cli: installing rerun-sdk==$version into $venv (had: '${have:-none}')" >&2
    python3 -m venv "$venv" >&2
    "$venv/bin/python" -m pip install --quiet --disable-pip-version-check "rerun-sdk==$version" >&2
fi
# No network here for usage statistics: switch them off (writes rerun's user config).
"$bin" analytics disable >&2 || true
"$bin" --version >&2
echo "$bin"
