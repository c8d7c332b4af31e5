#!/usr/bin/env bash
# Set up everything the two README commands need, once; later runs take seconds.
#   1. find a Python 3.12 (python3.12 on PATH, else pyenv), else explain how to get one
#   2. create .venv with it
#   3. pip install the project (editable) when pyproject.toml changed
#   4. generate + build the ROS 2 interfaces (rosidl, cmake) into .venv when a .msg/.srv changed
#   5. compile the simulation's numba kernels into numba's cache when their sources changed
# Stamp files in .venv/.stamps hold the hash of what each step was built from.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
VENV=$ROOT/.venv
STAMPS=$VENV/.stamps

log() { printf '[bootstrap] %s\n' "$*"; }

find_python312() {
    local cand
    for cand in python3.12 python3; do
        if command -v "$cand" >/dev/null 2>&1 && "$cand" -c 'import sys; assert sys.version_info[:2] == (3, 12)' 2>/dev/null; then
            command -v "$cand"; return 0
        fi
    done
    if command -v pyenv >/dev/null 2>&1; then
        local prefix
        if prefix=$(pyenv prefix 3.12 2>/dev/null) && [ -x "$prefix/bin/python3.12" ]; then
            echo "$prefix/bin/python3.12"; return 0
        fi
    fi
    return 1
}

hash_of() { cat "$@" | sha256sum | cut -c1-16; }

if [ ! -x "$VENV/bin/python" ] || ! "$VENV/bin/python" -c 'import sys; assert sys.version_info[:2] == (3, 12)' 2>/dev/null; then
    if ! PY=$(find_python312); then
        cat >&2 <<'MSG'
[bootstrap] error: Catchwater needs Python 3.12 (the ROS 2 Jazzy wheels are built for it), and none was found.
  Install one, e.g. `pyenv install 3.12` (then this script finds it through `pyenv prefix 3.12`),
  or your distribution's python3.12 package with venv support, and run the command again.
MSG
        exit 1
    fi
    log "creating .venv with $PY"
    rm -rf "$VENV"
    "$PY" -m venv "$VENV"
    "$VENV/bin/python" -m pip install -q --upgrade pip
fi
mkdir -p "$STAMPS"

deps_hash=$(hash_of pyproject.toml)
if [ "$(cat "$STAMPS/deps" 2>/dev/null)" != "$deps_hash" ]; then
    log "installing Python dependencies (first time: about a minute)"
    "$VENV/bin/python" -m pip install -q -e ".[interfaces,dev]" > "$STAMPS/pip.log" 2>&1 \
        || { echo "[bootstrap] error: pip install failed; see $STAMPS/pip.log" >&2; tail -30 "$STAMPS/pip.log" >&2; exit 1; }
    echo "$deps_hash" > "$STAMPS/deps"
fi

IFACE=catchwater_msgs_py/interfaces
iface_hash=$(hash_of $IFACE/package.xml $IFACE/CMakeLists.txt $IFACE/msg/*.msg $IFACE/srv/*.srv)
if [ "$(cat "$STAMPS/interfaces" 2>/dev/null)" != "$iface_hash" ] || ! "$VENV/bin/python" -c 'import catchwater_msgs.msg' 2>/dev/null; then
    for tool in cmake cc; do
        command -v $tool >/dev/null 2>&1 || { echo "[bootstrap] error: '$tool' is required to build the ROS 2 interfaces (install cmake and a C compiler)" >&2; exit 1; }
    done
    log "building ROS 2 interfaces catchwater_msgs (first time: about a minute)"
    BUILD=$ROOT/build/interfaces
    rm -rf "$BUILD"; mkdir -p "$ROOT/build"
    export AMENT_PREFIX_PATH=$VENV CMAKE_PREFIX_PATH=$VENV
    cmake -S $IFACE -B "$BUILD" -DCMAKE_INSTALL_PREFIX="$VENV" -DPython3_EXECUTABLE="$VENV/bin/python" \
        -DBUILD_TESTING=OFF -DCMAKE_BUILD_TYPE=Release > "$BUILD.log" 2>&1 \
        && cmake --build "$BUILD" -j"$(nproc)" >> "$BUILD.log" 2>&1 \
        && cmake --install "$BUILD" >> "$BUILD.log" 2>&1 \
        || { echo "[bootstrap] error: interface build failed; see $BUILD.log" >&2; tail -30 "$BUILD.log" >&2; exit 1; }
    "$VENV/bin/python" -c 'from catchwater_msgs.msg import World; from catchwater_msgs.srv import JoinGame' \
        || { echo "[bootstrap] error: catchwater_msgs built but does not import" >&2; exit 1; }
    echo "$iface_hash" > "$STAMPS/interfaces"
fi

# The simulation's numba kernels, compiled once into numba's cache (beside their sources, in __pycache__), so
# that the first game — and the first test — does not wait the better part of a minute for them.
kernels_hash=$(hash_of catchwater_sim/sph/*.py)
if [ "$(cat "$STAMPS/kernels" 2>/dev/null)" != "$kernels_hash" ] || ! ls catchwater_sim/sph/__pycache__/*.nbi >/dev/null 2>&1; then
    log "compiling the simulation's kernels (first time: under a minute)"
    "$VENV/bin/python" -c 'from catchwater_sim.config import SimConfig; from catchwater_sim.water import warm_up; warm_up(SimConfig(threads=1))' \
        > "$STAMPS/kernels.log" 2>&1 \
        || { echo "[bootstrap] error: the simulation's kernels did not compile; see $STAMPS/kernels.log" >&2; tail -30 "$STAMPS/kernels.log" >&2; exit 1; }
    echo "$kernels_hash" > "$STAMPS/kernels"
fi
