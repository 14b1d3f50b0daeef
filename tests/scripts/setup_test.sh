#!/usr/bin/env bash
# scripts/setup.sh when it cannot install (--check: as for a user without
# root): it names what each component lacks, exits 0 when the core can be
# built, 1 when it cannot, and 1 under --strict. Packages are made to look
# missing by a dpkg-query first on the PATH that says so for them.
set -euo pipefail
here=$(cd "$(dirname "$0")/../.." && pwd)
fake=$(mktemp -d)
trap 'rm -rf "$fake"' EXIT
cat > "$fake/dpkg-query" <<'SH'
#!/bin/sh
for a; do last=$a; done
for p in $KEEPOUT_FAKE_MISSING; do [ "$p" = "$last" ] && exit 1; done
exec /usr/bin/dpkg-query "$@"
SH
chmod +x "$fake/dpkg-query"
fail() { echo "setup_test: FAILED: $*" >&2; exit 1; }
run() { env -u KEEPOUT_SETUP_STRICT PATH="$fake:$PATH" KEEPOUT_FAKE_MISSING="$1" bash "$here/scripts/setup.sh" --check "${@:2}" 2>&1; }

out=$(run "libsdl2-dev libopencv-contrib-dev" viewer robots python) || fail "a missing viewer made setup fail: $out"
grep -q "^  viewer: libsdl2-dev$" <<<"$out" || fail "viewer's package not named: $out"
grep -q "^  robots: libopencv-contrib-dev$" <<<"$out" || fail "robots' package not named: $out"
grep -q "apt-get install libsdl2-dev libopencv-contrib-dev" <<<"$out" || fail "no install line: $out"
grep -q "building with what is there" <<<"$out" || fail "does not say the build goes on: $out"
if out=$(run "libfmt-dev libsdl2-dev"); then fail "a missing core package did not fail: $out"; fi
grep -q "the core cannot be built without: libfmt-dev" <<<"$out" || fail "core's package not named: $out"
if out=$(run "libsdl2-dev" --strict viewer); then fail "--strict passed with a package missing"; fi
out=$(run "" core viewer) || fail "nothing missing failed: $out"
[ -z "$out" ] || fail "nothing missing printed: $out"
echo "setup_test: passed"
