#!/bin/sh
# Builds `dusk-worker` of an earlier commit (the previous release) once, for
# tests/test_compat.py (`make test-compat`), and prints the binary's path
# on stdout (everything else goes to stderr).
#
#   tests/compat/build_old_worker.sh [COMMIT]     # default aee46dd
#
# The commit is checked out with `git worktree add --detach` into
# .tools/compat/worktree-SHORT (git-ignored) and built there with
# `cargo build --locked --profile test -p dusk-worker`, CARGO_TARGET_DIR
# being .tools/compat/target, which persists between runs (a rebuild
# recompiles only the workspace's own crates). The binary is copied to
# .tools/compat/bin/dusk-worker-SHORT; when that file exists nothing is
# built. The worktree is removed again after a successful build
# (COMPAT_KEEP_WORKTREE=1 keeps it); the main checkout's files and index
# are never touched.
set -eu

commit=${1:-aee46dd}
root=$(git rev-parse --show-toplevel)
cd "$root"
full=$(git rev-parse --verify --quiet "$commit^{commit}") || {
	echo "build_old_worker: no commit $commit in this repository" >&2
	exit 1
}
short=$(git rev-parse --short=7 "$full")
dir=$root/.tools/compat
worktree=$dir/worktree-$short
target=$dir/target
binary=$dir/bin/dusk-worker-$short

if [ -x "$binary" ]; then
	echo "build_old_worker: $binary exists (dusk-worker of $short); not rebuilding" >&2
	echo "$binary"
	exit 0
fi

mkdir -p "$dir/bin"
# A worktree left by an interrupted run is re-created from scratch: its
# registration removed first, then any stale registrations pruned.
if git worktree list --porcelain | grep -qx "worktree $worktree"; then
	echo "build_old_worker: removing the old worktree $worktree" >&2
	git worktree remove --force "$worktree"
fi
git worktree prune
rm -rf "$worktree"
git worktree add --detach "$worktree" "$full" >&2

started=$(date +%s)
echo "build_old_worker: building dusk-worker of $(git log --oneline -1 "$full" | cut -c1-72) in $worktree" >&2
(cd "$worktree" && CARGO_TARGET_DIR=$target cargo build --locked --profile test -p dusk-worker) >&2
cp "$target/debug/dusk-worker" "$binary.tmp"
mv "$binary.tmp" "$binary"
echo "build_old_worker: built $binary in $(($(date +%s) - started)) s" >&2

if [ "${COMPAT_KEEP_WORKTREE:-0}" != 1 ]; then
	git worktree remove --force "$worktree"
	git worktree prune
fi
echo "$binary"
