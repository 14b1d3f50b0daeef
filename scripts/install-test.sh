#!/usr/bin/env bash
# An installed keepout used as its users use it (docs/INSTALL.md):
#
#   scripts/install-test.sh BUILD [--headless]
#
# cmake --install BUILD into a fresh prefix; the installed keepout run from
# another folder; examples/cpp built against the prefix with find_package and
# with pkg-config, and run; the relocatable tarball (cpack -G TGZ) unpacked
# elsewhere and run. With --headless (the headless preset): keepout links no
# SDL2, X11, audio, Wayland, OpenCV or protobuf library (ldd), and the commands
# of the components left out say so and how to get them. Exits non-zero, naming
# the check, at the first that fails.
set -euo pipefail

[ $# -ge 1 ] || { echo "usage: $0 BUILD [--headless]" >&2; exit 2; }
build=$(cd "$1" && pwd)
headless=0
[ "${2:-}" = "--headless" ] && headless=1
here=$(cd "$(dirname "$0")/.." && pwd)
work=$(mktemp -d "${TMPDIR:-/tmp}/keepout-install.XXXXXX")
trap 'rm -rf "$work"' EXIT

fail() { echo "install-test: FAILED: $*" >&2; exit 1; }
step() { echo "install-test: $*" >&2; }

prefix=$work/prefix
step "cmake --install $build --prefix $prefix"
cmake --install "$build" --prefix "$prefix" >/dev/null
for f in bin/keepout include/keepout/env.h include/keepout/match.h lib/libkeepout_experiment.a lib/libkeepout_geom.a \
         lib/cmake/keepout/keepoutConfig.cmake lib/cmake/keepout/keepoutConfigVersion.cmake \
         lib/cmake/keepout/keepoutTargets.cmake lib/pkgconfig/keepout.pc share/keepout/configs/table1.toml \
         share/doc/keepout/INSTALL.md share/doc/keepout/examples/cpp/CMakeLists.txt; do
  [ -e "$prefix/$f" ] || fail "the install has no $f"
done

# the installed command, from a folder that is not the checkout
cd "$work"
version=$("$prefix/bin/keepout" --version)
step "installed: $version"
[[ "$version" == "keepout "* ]] || fail "keepout --version printed '$version'"
out=$("$prefix/bin/keepout" play --attacker heuristic --defender random --trials 20 --seed 3 --json)
[[ "$out" == *'"trials":20'* || "$out" == *'"trials": 20'* ]] || fail "installed keepout play printed: $out"
"$prefix/bin/keepout" config --config "$prefix/share/keepout/configs/table1.toml" >/dev/null \
  || fail "the installed configs/table1.toml does not check"

# a project of its own, with find_package
step "examples/cpp with find_package(keepout CONFIG), CMAKE_PREFIX_PATH=$prefix"
cmake -S "$here/examples/cpp" -B "$work/example" -G Ninja -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_PREFIX_PATH="$prefix" >"$work/example.log" 2>&1 || { cat "$work/example.log" >&2; fail "configuring examples/cpp"; }
cmake --build "$work/example" >>"$work/example.log" 2>&1 || { cat "$work/example.log" >&2; fail "building examples/cpp"; }
out=$("$work/example/keepout_example" 100 5)
step "  $out"
[[ "$out" == "grawolf v heuristic: 100 trials, attacker won "* ]] || fail "examples/cpp printed: $out"
# the same seed, the same games, whichever way it is built
want=$out

step "examples/cpp with pkg-config"
flags=$(PKG_CONFIG_PATH="$prefix/lib/pkgconfig" pkg-config --cflags --libs keepout) || fail "pkg-config keepout"
# shellcheck disable=SC2086
c++ -O2 "$here/examples/cpp/play.cc" -o "$work/pc_example" $flags || fail "building examples/cpp with pkg-config"
out=$("$work/pc_example" 100 5)
[ "$out" = "$want" ] || fail "the pkg-config build printed '$out', the CMake build '$want'"

# the components: asked for, they are there (with what they link found), or
# find_package says the build left them out
mkdir -p "$work/components"
cat > "$work/components/CMakeLists.txt" <<'EOF'
cmake_minimum_required(VERSION 3.25)
project(components LANGUAGES CXX)
find_package(keepout CONFIG REQUIRED COMPONENTS ssl robots)
get_target_property(deps keepout::loop INTERFACE_LINK_LIBRARIES)
message(STATUS "keepout::loop links: ${deps}")
EOF
if [ "$headless" -eq 1 ]; then
  if cmake -S "$work/components" -B "$work/components/build" -DCMAKE_PREFIX_PATH="$prefix" >"$work/c.log" 2>&1; then
    fail "find_package(keepout COMPONENTS ssl robots) succeeded on a headless install"
  fi
  # (CMake wraps the message at a width of its own: compared with white space folded)
  tr -s ' \n' '  ' <"$work/c.log" | grep -q "built without its component ssl" || { cat "$work/c.log" >&2; fail "find_package did not say the component was left out"; }
  step "find_package(keepout COMPONENTS ssl robots) on the headless install: refused, naming the component"
else
  cmake -S "$work/components" -B "$work/components/build" -DCMAKE_PREFIX_PATH="$prefix" >"$work/c.log" 2>&1 \
    || { cat "$work/c.log" >&2; fail "find_package(keepout COMPONENTS ssl robots)"; }
  step "find_package(keepout COMPONENTS ssl robots): found, with keepout::ssl, keepout::vision and keepout::loop"
  [ -x "$prefix/bin/keepout-robot" ] || fail "the install has no keepout-robot"
  "$prefix/bin/keepout" track --help >/dev/null || fail "the installed keepout cannot run keepout-robot (track --help)"
  if [ -f "$build/python/keepout/_version.py" ]; then
    py=$(sed -n 's/^python = "\(.*\)"$/\1/p' "$build/python/keepout/_version.py")
    pv=$(cd "$work" && env -u PYTHONPATH PYTHONPATH="$prefix/lib/python3/dist-packages" "$py" -c \
         "import keepout; print(keepout.__version__, keepout.__file__)")
    [[ "$pv" == "$(cut -d' ' -f2 <<<"$version") $prefix/"* ]] \
      || fail "the installed Python package says '$pv', keepout --version '$version'"
    step "  the installed Python package: $pv"
    # keepout experiment --agent finds the installed package beside the binary, with no PYTHONPATH
    cat > "$work/mine.py" <<'EOF2'
def make(info):
    class Still:
        def start(self, obs): return -1
        def step(self, reward, obs): return -1
        def end(self, reward, obs): pass
        def policy(self, obs): return [1.0] * info["actions"]
    return Still()
EOF2
    (cd "$work" && env -u PYTHONPATH "$prefix/bin/keepout" experiment "$prefix/share/keepout/configs/table1.toml" \
       --agent mine=mine.py:make --quick --db "$work/agent.db" --set 'experiment.pairings=["mine:random"]' \
       --set 'experiment.report_attacker_wins=[]' --set 'experiment.protocols=["online"]' \
       --set experiment.quick_seeds=1 >"$work/agent.log" 2>&1) \
      || { cat "$work/agent.log" >&2; fail "the installed keepout experiment --agent"; }
    grep -q "^online *mine *random" "$work/agent.log" || { cat "$work/agent.log" >&2; fail "keepout experiment --agent printed no row of mine"; }
    step "  keepout experiment --agent runs the installed Python package's keepout.experiment"
  fi
fi

if [ "$headless" -eq 1 ]; then
  step "ldd of the headless keepout"
  libs=$(ldd "$prefix/bin/keepout")
  n=$(grep -c "=>" <<<"$libs" || true)
  bad=$(grep -Ei "libSDL|libX|libxcb|pulse|wayland|asound|libopencv|libprotobuf|libbluetooth|libpython" <<<"$libs" || true)
  [ -z "$bad" ] || fail "the headless keepout links: $bad"
  step "  $n shared libraries, none of SDL2, X11, audio, Wayland, OpenCV, protobuf, BlueZ, Python"
  for cmd in "view" "ssl encode" "robot --help" "track --help"; do
    # shellcheck disable=SC2086
    if err=$("$prefix/bin/keepout" $cmd </dev/null 2>&1); then fail "keepout $cmd succeeded in a headless build"; fi
    [[ "$err" == *"apt-get install"* ]] || fail "keepout $cmd in a headless build did not say how to get it: $err"
  done
  step "  view, ssl, robot and track say they were left out and how to get them"
fi

step "relocatable tarball (cpack -G TGZ), unpacked in another folder"
(cd "$build" && cpack -G TGZ -B "$work/cpack" >"$work/cpack.log" 2>&1) || { cat "$work/cpack.log" >&2; fail "cpack -G TGZ"; }
tarball=$(ls "$work"/cpack/keepout-*.tar.gz)
mkdir -p "$work/elsewhere/deep/er"
tar -xzf "$tarball" -C "$work/elsewhere/deep/er"
moved=$(ls -d "$work"/elsewhere/deep/er/keepout-*)
readelf -d "$moved/bin/keepout" | grep -q 'RUNPATH.*\$ORIGIN\|RPATH.*\$ORIGIN' || fail "the tarball's keepout has no \$ORIGIN run path"
v2=$("$moved/bin/keepout" --version)
[ "$v2" = "$version" ] || fail "the tarball's keepout says '$v2', the install '$version'"
"$moved/bin/keepout" play --trials 5 --seed 1 >/dev/null || fail "the tarball's keepout play"
step "  $(basename "$tarball"): $(du -h "$tarball" | cut -f1), runs from $moved"
step "all passed"
