#!/usr/bin/env bash
# Idempotent set-up of the workspace: virtual environment in .venv, pinned requirements,
# build of contact_aware_msgs (ament_cmake + rosidl) into the environment, editable installs of
# the Python packages. Needs Python 3.11, a C/C++ compiler, cmake and make (installed with
# apt-get when missing and we are root). Each step is skipped when its inputs did not change.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$ROOT/.venv"
cd "$ROOT"

log() { printf '[setup] %s\n' "$*"; }

# --- system tools ------------------------------------------------------------------------------
missing=()
command -v cmake >/dev/null 2>&1 || missing+=(cmake)
command -v make >/dev/null 2>&1 || missing+=(make)
command -v cc >/dev/null 2>&1 || missing+=(gcc)
command -v c++ >/dev/null 2>&1 || missing+=(g++)
if [ ${#missing[@]} -gt 0 ]; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    log "installing ${missing[*]} with apt-get"
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >/dev/null
  else
    echo "[setup] missing tools: ${missing[*]} (install them, then re-run)" >&2; exit 1
  fi
fi

PY="${PYTHON:-}"
if [ -z "$PY" ]; then
  for c in python3.11 python3; do
    if command -v "$c" >/dev/null 2>&1 && "$c" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))'; then PY="$c"; break; fi
  done
fi
[ -n "$PY" ] || { echo "[setup] Python 3.11 is required (set PYTHON=...)" >&2; exit 1; }

# --- virtual environment and requirements ---------------------------------------------------
if [ ! -x "$VENV/bin/python" ]; then
  log "creating $VENV"
  "$PY" -m venv "$VENV"
fi
hash_of() { cat "$@" | sha256sum | cut -c1-16; }
req_hash=$(hash_of requirements.txt requirements-lock.txt)
if [ "$(cat "$VENV/.stamp-requirements" 2>/dev/null)" != "$req_hash" ]; then
  log "installing pinned requirements"
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check -r requirements.txt -c requirements-lock.txt
  echo "$req_hash" > "$VENV/.stamp-requirements"
  rm -f "$VENV/.stamp-msgs" "$VENV/.stamp-packages"
fi

# --- contact_aware_msgs -------------------------------------------------------------------------
export AMENT_PREFIX_PATH="$VENV"
msgs_hash=$(hash_of contact_aware_msgs/package.xml contact_aware_msgs/CMakeLists.txt contact_aware_msgs/msg/* contact_aware_msgs/action/* cmake/fix_wheel_include_dirs.cmake)
if [ "$(cat "$VENV/.stamp-msgs" 2>/dev/null)" != "$msgs_hash" ]; then
  log "building contact_aware_msgs"
  rm -rf build/contact_aware_msgs && mkdir -p build/contact_aware_msgs
  (
    cd build/contact_aware_msgs
    export PATH="$VENV/bin:$PATH"
    cmake "$ROOT/contact_aware_msgs" \
      -DCMAKE_PROJECT_INCLUDE="$ROOT/cmake/fix_wheel_include_dirs.cmake" \
      -DCMAKE_PREFIX_PATH="$VENV" -DCMAKE_INSTALL_PREFIX="$VENV" \
      -DPython3_EXECUTABLE="$VENV/bin/python" -DBUILD_TESTING=OFF -DCMAKE_BUILD_TYPE=Release \
      > cmake.log 2>&1 || { tail -40 cmake.log; exit 1; }
    make -j"$(nproc)" > make.log 2>&1 || { tail -40 make.log; exit 1; }
    make install > install.log 2>&1 || { tail -40 install.log; exit 1; }
  )
  echo "$msgs_hash" > "$VENV/.stamp-msgs"
fi

# --- editable installs of the ament_python packages --------------------------------------------
PKGS=(contact_aware_common franka_sim_bridge contact_aware_control contact_aware_planning contact_aware_bringup)
pkg_hash=$(hash_of $(for p in "${PKGS[@]}"; do echo "$p/setup.py" "$p/setup.cfg" "$p/package.xml"; done))
if [ "$(cat "$VENV/.stamp-packages" 2>/dev/null)" != "$pkg_hash" ]; then
  log "installing the Python packages (editable)"
  args=()
  for p in "${PKGS[@]}"; do args+=(-e "$ROOT/$p"); done
  # compat mode: a path entry per package, so that the source folders of the same name in the
  # repository root cannot shadow the packages as namespace packages.
  mkdir -p build
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check --no-deps --no-build-isolation \
    --config-settings editable_mode=compat "${args[@]}" > build/pip-editable.log 2>&1 \
    || { tail -40 build/pip-editable.log; exit 1; }
  echo "$pkg_hash" > "$VENV/.stamp-packages"
fi
log "ready ($VENV)"
