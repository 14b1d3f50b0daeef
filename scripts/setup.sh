#!/usr/bin/env bash
# The Debian (or Ubuntu) packages keepout builds with, by component (docs/INSTALL.md):
#
#   scripts/setup.sh [--check] [--strict] [COMPONENT...]
#
# COMPONENT: core (the library, the simulator, learners, experiments and the
# keepout command line), viewer (SDL2), robots (OpenCV with ArUco, BlueZ),
# ssl (protobuf), python (the module, numpy), deep (PyTorch), tests (GoogleTest,
# pytest, clang's sanitizers and libFuzzer, Google Benchmark), or all (the
# default). Missing packages are installed with apt-get, as root or through
# sudo. When that cannot be done (no root, no sudo, --check), it prints which
# packages each component lacks and exits 0 if the core has what it needs: the
# build configures with what is there and leaves the rest out, saying which
# (CMake's component summary). --strict (make test): anything missing is an
# error. Idempotent and quiet when everything is already there.
set -euo pipefail

check=0
strict=${KEEPOUT_SETUP_STRICT:-0}
asked=()
for a in "$@"; do
  case "$a" in
    --check) check=1 ;;
    --strict) strict=1 ;;
    -h|--help) sed -n '2,16p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    core|viewer|robots|ssl|python|deep|tests|all) asked+=("$a") ;;
    *) echo "setup: unknown component '$a' (core, viewer, robots, ssl, python, deep, tests, all)" >&2; exit 2 ;;
  esac
done
[ ${#asked[@]} -gt 0 ] || asked=(all)
for a in "${asked[@]}"; do
  [ "$a" = all ] && asked=(core viewer robots ssl python deep tests) && break
done

# the release: package names that differ between Debian 12 (bookworm) and 13 (trixie)
codename=""
[ -r /etc/os-release ] && codename=$(. /etc/os-release && echo "${VERSION_CODENAME:-}")
case "$codename" in
  bookworm) clang_rt=libclang-rt-14-dev ;;
  trixie) clang_rt=libclang-rt-19-dev ;;
  *)  # another release: the sanitizer runtime of the clang it ships, when apt knows it
    v=$(apt-cache depends clang 2>/dev/null | sed -n 's/.*Depends: clang-\([0-9]*\)$/\1/p' | head -1)
    clang_rt=libclang-rt-${v:-14}-dev ;;
esac

declare -A packages=(
  [core]="build-essential cmake ninja-build pkg-config libtomlplusplus-dev libcli11-dev libfmt-dev
          nlohmann-json3-dev zlib1g-dev libsqlite3-dev libpng-dev libfreetype-dev fonts-dejavu-core"
  [viewer]="libsdl2-dev"
  [robots]="libopencv-dev libopencv-contrib-dev libbluetooth-dev"
  [ssl]="libprotobuf-dev protobuf-compiler"
  [python]="python3 python3-dev python3-numpy pybind11-dev python3-venv python3-setuptools python3-wheel python3-pil python3-tk
            python3-matplotlib"
  [deep]="python3-torch libopenblas0-serial"
  [tests]="libgtest-dev libgmock-dev libbenchmark-dev python3-pytest python3-hypothesis sqlite3 ffmpeg git
           clang $clang_rt"
)

installed() { dpkg-query -W -f='${Status}' "$1" 2>/dev/null | grep -q "install ok installed"; }

declare -A lacks=()
missing=()
for c in "${asked[@]}"; do
  for p in ${packages[$c]}; do
    installed "$p" && continue
    lacks[$c]+=" $p"
    [[ " ${missing[*]} " == *" $p "* ]] || missing+=("$p")
  done
done
[ ${#missing[@]} -eq 0 ] && exit 0

sudo=""
can_install=1
if ! command -v dpkg-query >/dev/null || ! command -v apt-get >/dev/null; then
  can_install=0
elif [ "$(id -u)" -ne 0 ]; then
  if command -v sudo >/dev/null && sudo -n true 2>/dev/null; then sudo="sudo -n"; else can_install=0; fi
fi
[ "$check" -eq 1 ] && can_install=0

if [ "$can_install" -eq 1 ]; then
  echo "setup: installing ${missing[*]}" >&2
  export DEBIAN_FRONTEND=noninteractive
  $sudo apt-get update -qq
  $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
  exit 0
fi

why="not installed"
[ "$check" -eq 1 ] || why="not installed, and this user cannot install them (no root, no sudo without a password)"
echo "setup: packages $why, by component:" >&2
for c in "${asked[@]}"; do
  [ -n "${lacks[$c]:-}" ] && echo "  $c:${lacks[$c]}" >&2
done
echo "setup: as root: apt-get install ${missing[*]}" >&2
echo "setup: or build without root (docs/INSTALL.md): a user prefix, a wheel into a venv or conda environment" >&2
if [ "$strict" -eq 1 ]; then
  echo "setup: --strict: every component is needed here" >&2
  exit 1
fi
if [ -n "${lacks[core]:-}" ]; then
  echo "setup: the core cannot be built without:${lacks[core]}" >&2
  exit 1
fi
echo "setup: building with what is there; CMake leaves out the components whose libraries are missing" >&2
exit 0
