#!/usr/bin/env bash
# Bootstrap the project's virtual environment on a fresh machine; quick when up to date.
#  1. Debian packages for headless OpenGL (EGL, else OSMesa) when missing: installed when root,
#     otherwise named.
#  2. Debian's chromium + chromium-driver (the viewer's browser test) when missing, likewise.
#  3. .venv with torch==2.13.0 first (the CPU wheel this machine has on disk; pyproject allows
#     any torch >= 2.4), then the project editable with its dev extras.
# A stamp file keyed on pyproject.toml's hash skips step 3 when nothing changed.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
VENV=.venv
STAMP=$VENV/.hsi-sim-installed

have_gl() {
  ldconfig -p 2>/dev/null | grep -qE 'libEGL\.so\.1|libOSMesa\.so' || return 1
  ldconfig -p 2>/dev/null | grep -qE 'libEGL_mesa|libOSMesa\.so' || return 1
}
if ! have_gl; then
  pkgs="libegl1 libegl-mesa0 libgl1-mesa-dri libosmesa6"
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    echo "bootstrap: installing headless OpenGL packages: $pkgs"
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $pkgs >/dev/null
  else
    echo "bootstrap: no headless OpenGL found; install with: sudo apt-get install $pkgs" >&2
  fi
fi

# Headless Chromium and its driver for the browser test of `hsi-sim view` (tests/test_view_browser.py
# skips, saying why, where they are missing); not needed to run hsi-sim itself.
if ! command -v chromium >/dev/null || ! command -v chromedriver >/dev/null; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    echo "bootstrap: installing chromium and chromium-driver (the viewer's browser test)"
    { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver >/dev/null; } \
      || echo "bootstrap: could not install chromium (the viewer's browser test will skip)" >&2
  else
    echo "bootstrap: no chromium / chromedriver; the viewer's browser test skips (sudo apt-get install chromium chromium-driver)" >&2
  fi
fi

if [ ! -x $VENV/bin/python ]; then
  echo "bootstrap: creating $VENV"
  $PY -m venv $VENV
fi
want=$(sha256sum pyproject.toml | cut -d' ' -f1)
if [ -f $STAMP ] && [ "$(cat $STAMP)" = "$want" ]; then
  exit 0
fi
$VENV/bin/python -m pip install -q --upgrade pip 2>&1 | grep -v 'is ignored' || true
if ! $VENV/bin/python -c 'import torch' 2>/dev/null; then
  echo "bootstrap: installing torch==2.13.0 (CPU build)"
  $VENV/bin/python -m pip install -q torch==2.13.0 2>&1 | grep -v 'is ignored' || true
fi
echo "bootstrap: installing hsi-sim (editable, dev extras)"
$VENV/bin/python -m pip install -q -e '.[dev]' 2>&1 | grep -v 'is ignored' || true
$VENV/bin/python -c 'import hsi_sim, mujoco, torch' \
  || { echo "bootstrap: install failed (see pip output above)" >&2; exit 1; }
echo "$want" > $STAMP
