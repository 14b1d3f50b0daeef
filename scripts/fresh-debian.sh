#!/usr/bin/env bash
# The README's two commands on a fresh Debian root file system (docs/INSTALL.md):
#
#   scripts/fresh-debian.sh RELEASE [--root DIR] [--keep] [--copy FILE]... [--no-clone] [COMMAND...]
#
# RELEASE is bookworm (12) or trixie (13). mmdebstrap makes a minimal Debian
# (the "minbase" variant, plus make, git and ca-certificates: what it takes to
# clone and type the README's commands) from deb.debian.org in about 30 s; this
# checkout's HEAD is cloned into it (/root/keepout) and COMMAND runs there under
# chroot, as root (default: `make demo` then `make test`, each timed). It is
# the same set of steps as the Containerfile's, on a machine that cannot run
# containers. Needs root and mmdebstrap (apt-get install mmdebstrap).
#
# --copy FILE puts FILE in /root/keepout of the root (a package to install:
# scripts/package-test.sh); --no-clone leaves the checkout out. The root
# (default /var/tmp/keepout-fresh-RELEASE) is removed at the end unless --keep.
set -euo pipefail

usage() { echo "usage: $0 bookworm|trixie [--root DIR] [--keep] [--copy FILE]... [--no-clone] [COMMAND...]" >&2; exit 2; }
[ $# -ge 1 ] || usage
release=$1; shift
case "$release" in bookworm|12) release=bookworm ;; trixie|13) release=trixie ;; *) usage ;; esac
root=/var/tmp/keepout-fresh-$release
keep=0
clone=1
copies=()
while [ $# -gt 0 ]; do
  case "$1" in
    --root) root=$2; shift 2 ;;
    --keep) keep=1; shift ;;
    --copy) copies+=("$(realpath "$2")"); shift 2 ;;
    --no-clone) clone=0; shift ;;
    --) shift; break ;;
    -*) usage ;;
    *) break ;;
  esac
done
command=("$@")
[ ${#command[@]} -gt 0 ] || command=(bash -c 'set -e; t0=$SECONDS; make demo; t1=$SECONDS; make test; t2=$SECONDS
  echo "fresh-debian: make demo ${0}: $((t1 - t0)) s, make test: $((t2 - t1)) s"' "$release")

[ "$(id -u)" -eq 0 ] || { echo "$0: needs root (mmdebstrap and chroot)" >&2; exit 1; }
command -v mmdebstrap >/dev/null || { echo "$0: needs mmdebstrap (apt-get install mmdebstrap)" >&2; exit 1; }
here=$(cd "$(dirname "$0")/.." && pwd)

mounted=()
cleanup() {
  local i
  for ((i = ${#mounted[@]} - 1; i >= 0; i--)); do umount -R -l "${mounted[i]}" 2>/dev/null || true; done
  if [ "$keep" -eq 1 ]; then
    echo "fresh-debian: kept $root" >&2
  elif mount | grep -q " $root/"; then  # never remove through a mount
    echo "fresh-debian: $root still has mounts; not removed" >&2
  else
    rm -rf --one-file-system "$root"
  fi
}
trap cleanup EXIT

if [ ! -x "$root/usr/bin/make" ]; then
  rm -rf --one-file-system "$root"
  t0=$SECONDS
  mmdebstrap --quiet --variant=minbase --include=make,git,ca-certificates \
    "$release" "$root" "deb http://deb.debian.org/debian $release main"
  echo "fresh-debian: $release root made in $((SECONDS - t0)) s ($root)" >&2
fi
# what a machine has that a bare root file system lacks: the kernel's file
# systems (the tests read /proc/self/exe and open pseudo-terminals), a
# resolver, and its own host name in /etc/hosts (Slurm's daemons and munge
# look it up: scripts/slurm-local.sh)
# (/sys and /dev whole, with what is mounted under them: slurmd needs
# /sys/fs/cgroup)
for fs in proc sys dev; do
  mkdir -p "$root/$fs"
  case $fs in
    proc) mount -t proc proc "$root/proc" ;;
    *) mount --rbind "/$fs" "$root/$fs"; mount --make-rslave "$root/$fs" ;;
  esac
  mounted+=("$root/$fs")
done
cp -L /etc/resolv.conf "$root/etc/resolv.conf"
host=$(hostname)
grep -qw "$host" "$root/etc/hosts" 2>/dev/null || echo "127.0.1.1 $host" >> "$root/etc/hosts"

rm -rf "$root/root/keepout"
if [ "$clone" -eq 1 ]; then
  git clone --quiet "$here" "$root/root/keepout"
else
  mkdir -p "$root/root/keepout"
fi
for f in "${copies[@]}"; do cp "$f" "$root/root/keepout/"; done
echo "fresh-debian: $release: running ${command[*]} in /root/keepout" >&2
chroot "$root" /usr/bin/env -i HOME=/root PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin \
  TERM=dumb LANG=C.UTF-8 bash -c 'cd /root/keepout && exec "$@"' bash "${command[@]}"
