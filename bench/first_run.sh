#!/bin/sh
# A newcomer's first minute (issue 25): a fresh clone, `pip install -e .` with the package
# cache warm, `gearfmu demo` with an empty object cache (every kernel compiles), the demo
# again, and `gearfmu build` of the demo's FMUs (host platform) with nothing changed. Wall and CPU time
# (user + sys, children included) of each step from /usr/bin/time.
#
#   sh bench/first_run.sh REPO [BRANCH] [WORKDIR]
#
# REPO: a path or URL git can clone; WORKDIR (default: a new temporary folder) is removed
# first. The object cache is WORKDIR/objcache, so nothing of the user's cache is used.
set -e
repo=$1
branch=${2:-main}
work=${3:-$(mktemp -d)}
rm -rf "$work"
mkdir -p "$work"
git clone -q -b "$branch" "$repo" "$work/clone"
cd "$work/clone"
export GEARFMU_CACHE_DIR="$work/objcache"
fmt="%C: %e s wall, %U s user, %S s sys"
python3 -m venv .venv
/usr/bin/time -f "$fmt" .venv/bin/pip install -q -e . 2>&1 | grep -v WARNING
/usr/bin/time -f "$fmt" .venv/bin/gearfmu demo
/usr/bin/time -f "$fmt" .venv/bin/gearfmu demo
/usr/bin/time -f "$fmt" .venv/bin/gearfmu build GearPair6 Motor Load --platforms linux64 || true
uptime
