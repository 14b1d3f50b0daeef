#!/usr/bin/env bash
# Installs the Debian packages keepout builds with, when any is missing.
# Idempotent and quiet when everything is already there.
set -euo pipefail

packages=(
  build-essential cmake ninja-build pkg-config
  libtomlplusplus-dev libcli11-dev libfmt-dev nlohmann-json3-dev
  libgtest-dev libgmock-dev libbenchmark-dev zlib1g-dev libsqlite3-dev
  python3 python3-matplotlib python3-dev python3-numpy python3-pytest python3-hypothesis python3-pil python3-venv python3-setuptools pybind11-dev
  libpng-dev libfreetype-dev fonts-dejavu-core libsdl2-dev ffmpeg
  libopencv-dev libopencv-contrib-dev libbluetooth-dev
  libprotobuf-dev protobuf-compiler
  clang libclang-rt-14-dev sqlite3
  python3-torch libopenblas0-serial
)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
[ ${#missing[@]} -eq 0 ] && exit 0

echo "setup: installing ${missing[*]}" >&2
sudo=""
if [ "$(id -u)" -ne 0 ]; then
  command -v sudo >/dev/null || { echo "setup: need root or sudo to install: ${missing[*]}" >&2; exit 1; }
  sudo=sudo
fi
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get update -qq
$sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
