#!/usr/bin/env bash
# Set up h2r on a fresh Debian/Ubuntu machine and run one job.
#   ./bootstrap.sh demo   -> set up, then convert the embedded example clip
#   ./bootstrap.sh test   -> set up, then run the whole test suite
#   ./bootstrap.sh video  -> set up, plus MediaPipe Hands for video input (.venv-mediapipe), then check it runs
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

if [ "$job" = video ]; then
  # mediapipe 0.10.21 (the last wheel with the hand models) pins numpy<2 and protobuf<5, so it gets its own
  # environment; h2r finds .venv-mediapipe/bin/python by itself (h2r/datasets/mediapipe_hands.py).
  [ -x .venv-mediapipe/bin/python ] || "$python" -m venv .venv-mediapipe
  if ! .venv-mediapipe/bin/python -c 'import sys; sys.exit(not (3, 9) <= sys.version_info[:2] <= (3, 12))'; then
    echo "mediapipe 0.10.21 needs Python 3.9-3.12; remove .venv-mediapipe and rerun with PYTHON=python3.12" >&2
    exit 2
  fi
  .venv-mediapipe/bin/python -m pip install -q --upgrade pip
  .venv-mediapipe/bin/python -m pip install -q "mediapipe==0.10.21" "opencv-contrib-python<4.12"  # 4.12+ need numpy 2
fi

export MUJOCO_GL="${MUJOCO_GL:-egl}"
case "$job" in
  demo) exec .venv/bin/h2r convert examples/hand_clip.npz --robot panda_inspire -o out/hand_clip --overwrite ;;
  test) shift || true; exec .venv/bin/python -m pytest "$@" ;;
  video) exec .venv/bin/python -m h2r.datasets.mediapipe_hands ;;  # runs it on one blank frame
  *) echo "usage: ./bootstrap.sh demo|test [pytest args]|video" >&2; exit 2 ;;
esac
