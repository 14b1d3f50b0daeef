#!/usr/bin/env bash
# The packages on a clean Debian root file system (docs/INSTALL.md):
#
#   scripts/package-test.sh [RELEASE] [BUILD]
#
# makes the .deb (cpack -G DEB) and the wheel (pip wheel) of BUILD (default
# build/release, built on this machine's release), then on a fresh RELEASE
# root (default bookworm; scripts/fresh-debian.sh, root and mmdebstrap) with no
# checkout: the wheel into a venv, then `apt install ./keepout_*.deb` with the
# dependencies it declares, and each one used.
set -euo pipefail
release=${1:-bookworm}
build=$(cd "${2:-build/release}" && pwd)
here=$(cd "$(dirname "$0")/.." && pwd)
out=$(mktemp -d "${TMPDIR:-/tmp}/keepout-packages.XXXXXX")
trap 'rm -rf "$out"' EXIT

(cd "$build" && cpack -G DEB -B "$out" >"$out/cpack.log" 2>&1) || { cat "$out/cpack.log" >&2; exit 1; }
deb=$(ls "$out"/keepout_*.deb)
py=$(sed -n 's/^python = "\(.*\)"$/\1/p' "$build/python/keepout/_version.py")
"$py" -m venv --system-site-packages "$out/venv"
env -u PYTHONPATH "$out/venv/bin/pip" wheel -q --no-build-isolation --no-index --no-deps -w "$out" "$build/python"
whl=$(ls "$out"/keepout-*.whl)
echo "package-test: $(basename "$deb") ($(du -h "$deb" | cut -f1)), $(basename "$whl") ($(du -h "$whl" | cut -f1))" >&2
dpkg-deb -f "$deb" Depends >&2

"$here/scripts/fresh-debian.sh" "$release" --no-clone --copy "$deb" --copy "$whl" bash -c '
set -euo pipefail
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
echo "package-test: the wheel into a venv (numpy from Debian)"
apt-get install -y -qq --no-install-recommends python3-venv python3-numpy >/dev/null
python3 -m venv --system-site-packages /root/venv
/root/venv/bin/pip install -q --no-index ./keepout-*.whl
# without the core'"'"'s shared libraries, the import says which is missing and what to install
if msg=$(cd / && /root/venv/bin/python -c "import keepout" 2>&1); then echo "package-test: imported without libfmt?"; exit 1; fi
grep -q "apt-get install libfmt9" <<<"$msg" || { echo "$msg"; exit 1; }
echo "package-test: without the runtime libraries the import says: ${msg##*ImportError: }"
apt-get install -y -qq --no-install-recommends libfmt9 libtomlplusplus3 libsqlite3-0 libpng16-16 libfreetype6 >/dev/null
(cd / && /root/venv/bin/python -c "import keepout; e = keepout.parallel_env(); e.reset(seed=1); print(\"package-test: wheel:\", keepout.__version__, keepout.__file__)")
echo "package-test: apt install ./keepout_*.deb"
apt-get install -y -qq --no-install-recommends ./keepout_*.deb >/dev/null
keepout --version
keepout play --attacker heuristic --defender random --trials 200 --seed 7 | tail -2
keepout experiment /usr/share/keepout/configs/table1.toml --quick --set experiment.seeds=2 --db /root/t.db >/dev/null
keepout export /root/t.db --csv /root/csv
echo "package-test: an experiment of the installed configs: $(($(wc -l < /root/csv/summary.csv) - 1)) summary rows"
keepout track --help >/dev/null && echo "package-test: keepout track runs keepout-robot"
(cd / && python3 -c "import keepout; print(\"package-test: deb python:\", keepout.__version__, keepout.__file__)")
echo "package-test: building examples/cpp against it (the core'"'"'s -dev packages, docs/INSTALL.md)"
apt-get install -y -qq --no-install-recommends g++ cmake make pkg-config libtomlplusplus-dev libfmt-dev \
  nlohmann-json3-dev zlib1g-dev libsqlite3-dev libpng-dev libfreetype-dev libbluetooth-dev >/dev/null
cmake -S /usr/share/doc/keepout/examples/cpp -B /root/example -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build /root/example >/dev/null
/root/example/keepout_example 100 5
echo "package-test: passed"
'
