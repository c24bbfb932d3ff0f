#!/usr/bin/env bash
# One-step set-up on a fresh Debian machine: the system libraries that off-screen
# rendering and Numba's OpenMP threading layer need, then segcal and its Python
# dependencies (pinned to the tested versions in constraints.txt).
set -euo pipefail
cd "$(dirname "$0")"

SYSTEM_PACKAGES="libegl1 libgl1-mesa-dri libgomp1"
if command -v apt-get >/dev/null 2>&1; then
    missing=""
    for p in $SYSTEM_PACKAGES; do
        dpkg -s "$p" >/dev/null 2>&1 || missing="$missing $p"
    done
    if [ -n "$missing" ]; then
        SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
        $SUDO apt-get update -qq
        DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends $missing
    fi
fi

python3 -m pip install -q --disable-pip-version-check -c constraints.txt -e ".[dev]"
