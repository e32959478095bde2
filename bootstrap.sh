#!/usr/bin/env bash
# Set up h2r on a fresh Debian/Ubuntu machine and run one job.
#   ./bootstrap.sh demo   -> set up, then convert the embedded example clip
#   ./bootstrap.sh test   -> set up, then run the whole test suite
# Creates (or reuses) a virtual environment at .venv in the repository root.
set -euo pipefail
cd "$(dirname "$0")"
job="${1:-demo}"

apt_packages=(libusb-1.0-0 libgl1 libegl1 libegl-mesa0 libgles2 libgomp1)
missing=()
for p in "${apt_packages[@]}"; do dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p"); done
if [ ${#missing[@]} -gt 0 ]; then
  sudo=""; [ "$(id -u)" -ne 0 ] && sudo="sudo"
  $sudo apt-get update -qq
  $sudo apt-get install -y -qq "${missing[@]}"
fi

python="${PYTHON:-python3}"
[ -x .venv/bin/python ] || "$python" -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q "torch==2.13.0"
extras="test"
[ "$job" = test ] && extras="test,wan"  # the tests also run the Wan2.1 adapter on tiny random configs
.venv/bin/python -m pip install -q -e ".[$extras]"

export MUJOCO_GL="${MUJOCO_GL:-egl}"
case "$job" in
  demo) exec .venv/bin/h2r convert examples/hand_clip.npz --robot panda_inspire -o out/hand_clip --overwrite ;;
  test) shift || true; exec .venv/bin/python -m pytest "$@" ;;
  *) echo "usage: ./bootstrap.sh demo|test [pytest args]" >&2; exit 2 ;;
esac
