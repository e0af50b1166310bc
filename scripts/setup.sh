#!/usr/bin/env bash
# Idempotent set-up: apt packages, a venv on the system interpreter, the project installed editable.
# Takes seconds when already done (a stamp file records the pyproject.toml it installed).
set -euo pipefail
cd "$(dirname "$0")/.."
APT_PKGS="python3-venv python3-openvdb libopenvdb-tools libegl1 libgl1 libosmesa6 libglx-mesa0 ffmpeg"
missing=""
for p in $APT_PKGS; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
if [ -n "$missing" ]; then
  echo "setup: installing apt packages:$missing"
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq $missing >/dev/null
fi
if [ ! -x .venv/bin/python ]; then
  echo "setup: creating .venv (system interpreter, system site packages for pyopenvdb)"
  /usr/bin/python3 -m venv --system-site-packages .venv
fi
stamp=.venv/.firesim-installed
want=$(sha1sum pyproject.toml | cut -d' ' -f1)
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
  echo "setup: pip install -e .[test,sweep,usd,blender]"
  .venv/bin/python -m pip install -q --upgrade pip
  .venv/bin/python -m pip install -q -e ".[test,sweep,usd,blender]"
  echo "$want" > "$stamp"
fi
