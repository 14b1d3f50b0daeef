#!/usr/bin/env bash
# Runs the README's tour (the sh block under "## A short tour"), top to bottom
# as written, in one shell, so that the README stays true.
#
#   scripts/tour.sh [--clone BUILD_DIR] [--list]
#
# With no option it runs in this checkout (after `make release`). --clone
# makes a fresh clone of this checkout's HEAD in a temporary folder, links
# BUILD_DIR there as build/release, and runs the tour in it: what a new user
# who has built keepout would do (the test Tour.ReadmeRunsTopToBottom).
# --list prints the commands and what is skipped, and runs nothing.
#
# The commands that need what a test machine does not have are shown and not
# run; each is named with its reason: a display, a camera, real robots, grSim,
# a Slurm cluster, or hours of computing. Every other command must succeed.
set -euo pipefail
src=$(cd "$(dirname "$0")/.." && pwd)
mode=run
build=""
case "${1:-}" in
  --clone) mode=clone; build=$(cd "${2:?--clone BUILD_DIR}" && pwd) ;;
  --list) mode=list ;;
  "") ;;
  *) echo "tour.sh: unknown option '$1' (--clone BUILD_DIR, --list)" >&2; exit 2 ;;
esac

# why a command is not run: the first pattern it matches
skip_reason() {
  case "$1" in
    *"keepout view"*) echo "needs a display" ;;
    *"track --source 0"*) echo "needs a camera" ;;
    *"configs/robots.toml --show"*) echo "needs NXT robots and a camera" ;;
    *'ssl.world="grsim"'*) echo "needs grSim running" ;;
    *"configs/robots_field.toml"*) echo "needs a real SSL field (SSL-Vision and a base station)" ;;
    *"--slurm"*"--submit"*) echo "needs a Slurm cluster" ;;
    *"slurm-local.sh start"*) echo "starts Slurm's services (scripts/slurm-test.sh tests them)" ;;
    *"study.py all"* | *"study.py deep"*) echo "hours of computing" ;;
    *"make bench"* | *"keepout_bench"*) echo "minutes of timing, not a test" ;;
    *) echo "" ;;
  esac
}

# the tour's lines, a command a line (continuations joined), comments dropped
commands() {
  awk '/^## A short tour/ { tour = 1; next }
       tour && /^```sh/ { inblock = 1; next }
       inblock && /^```/ { exit }
       inblock {
         line = $0
         sub(/[ \t]+#.*$/, "", line)
         if (line ~ /^[ \t]*#/ || line ~ /^[ \t]*$/) next
         if (cont != "") { sub(/^[ \t]+/, "", line); line = cont " " line }
         if (line ~ /\\$/) { sub(/[ \t]*\\$/, "", line); cont = line; next }
         cont = ""
         print line
       }' "$1/README.md"
}

dir="$src"
if [ "$mode" = clone ]; then
  work=$(mktemp -d)
  trap 'rm -rf "$work"' EXIT
  git clone -q "$src" "$work/keepout"
  dir="$work/keepout"
  mkdir -p "$dir/build"
  ln -s "$build" "$dir/build/release"
fi

n=0 skipped=0
script=""
while IFS= read -r cmd; do
  n=$((n + 1))
  why=$(skip_reason "$cmd")
  if [ -n "$why" ]; then
    skipped=$((skipped + 1))
    echo "tour: $n: not run ($why): $cmd"
    continue
  fi
  [ "$mode" = list ] && echo "tour: $n: $cmd"
  # each command echoed, run in the same shell (an export carries on), and timed
  script+="echo $(printf '%q' "tour: $n: $cmd")"$'\n'"t0=\$SECONDS"$'\n'"$cmd"$'\n'
  script+="echo \"tour: $n: \$((SECONDS - t0)) s\""$'\n'
done < <(commands "$dir")
[ "$n" -gt 0 ] || { echo "tour.sh: no commands found under '## A short tour' in $dir/README.md" >&2; exit 1; }
[ "$mode" = list ] && exit 0

cd "$dir"
start=$(date +%s)
# stdout of the commands goes to a log; a failing command stops the tour with its output
log=$(mktemp)
if ! bash -euo pipefail -c "$script" >"$log" 2>&1; then
  tail -30 "$log" >&2
  echo "tour.sh: the tour stopped at the command above (in $dir)" >&2
  rm -f "$log"
  exit 1
fi
grep '^tour: ' "$log" || true
rm -f "$log"
echo "tour: $((n - skipped)) of $n commands ran in order in $(( $(date +%s) - start )) s; $skipped not run (above)"
