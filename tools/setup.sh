#!/usr/bin/env bash
# Set up facade3d on a fresh machine: system libraries open3d needs, then .venv with
# the pinned packages. Safe to run again: it only installs what is missing.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${VENV:-.venv}
PYTHON=${PYTHON:-python3.11}
command -v "$PYTHON" >/dev/null || PYTHON=python3

# open3d links libusb-1.0 and a few GL/X libraries at import time (Debian names).
SYSTEM_LIBS="libusb-1.0.so.0:libusb-1.0-0 libGL.so.1:libgl1 libEGL.so.1:libegl1 libGLX.so.0:libglx0 libGLdispatch.so.0:libglvnd0 libX11.so.6:libx11-6 libxcb.so.1:libxcb1 libudev.so.1:libudev1"
missing=""
known=$(ldconfig -p)
for entry in $SYSTEM_LIBS; do
    grep -qF "${entry%%:*}" <<<"$known" || missing="$missing ${entry##*:}"
done
if [ -n "$missing" ]; then
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
        echo "setup: installing system libraries for open3d:$missing"
        apt-get update -qq
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $missing >/dev/null
    else
        echo "setup: open3d needs these system packages, which are missing:$missing" >&2
        echo "setup: install them (Debian/Ubuntu: sudo apt-get install$missing) and run again" >&2
        exit 1
    fi
fi

stamp="$VENV/.facade3d-installed"
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ]; then
    [ -x "$VENV/bin/python" ] || "$PYTHON" -m venv "$VENV"
    "$VENV/bin/python" -m pip install --quiet --upgrade pip
    # torch first and pinned: an unpinned torch would pull a multi-GB CUDA build.
    "$VENV/bin/python" -m pip install --quiet "torch==2.13.0"
    "$VENV/bin/python" -m pip install --quiet -e ".[test]"
    touch "$stamp"
fi
"$VENV/bin/python" -c "import open3d, torch, facade3d" || { echo "setup: the environment does not import; see the messages above" >&2; exit 1; }
echo "setup: $VENV ready"
