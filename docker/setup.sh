#!/usr/bin/env bash
# Idempotent set-up from nothing, shared by the Makefile (fresh machine, CI) and the Dockerfile:
#   - the Debian packages the stack needs (open3d needs libusb; MuJoCo offscreen needs EGL/OSMesa; the
#     headless Rerun viewer needs Mesa's Vulkan driver), installed only when missing;
#   - a virtual environment at .venv with the package and its test extras at the versions pinned in
#     constraints.txt (the whole environment the suite passes on), reinstalled only when pyproject.toml or
#     constraints.txt changed.
# A second run installs nothing.
set -euo pipefail
cd "$(dirname "$0")/.."

DEBIAN_PACKAGES="libusb-1.0-0 libgomp1 libgl1 libegl1 libegl-mesa0 libgl1-mesa-dri libgles2 libosmesa6 mesa-vulkan-drivers libvulkan1 git"

missing=()
for p in $DEBIAN_PACKAGES; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  echo "setup: installing Debian packages: ${missing[*]}" >&2
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

PY="${PYTHON:-python3}"
"$PY" -c 'import sys; assert sys.version_info >= (3, 11), f"binpick needs Python >= 3.11, got {sys.version}"'
if [ ! -x .venv/bin/python ]; then
  echo "setup: creating .venv" >&2
  "$PY" -m venv .venv
fi
want="$(cat pyproject.toml constraints.txt | sha256sum | cut -c1-16)"
if [ "$(cat .venv/.binpick-installed 2>/dev/null || true)" != "$want" ]; then
  echo "setup: installing binpick and its dependencies into .venv (first run: a few minutes)" >&2
  .venv/bin/python -m pip install -q --disable-pip-version-check --upgrade pip
  .venv/bin/python -m pip install -q --disable-pip-version-check -c constraints.txt -e '.[test]'
  echo "$want" > .venv/.binpick-installed
fi
