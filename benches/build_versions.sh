# Sourced by the benches that compare two versions of thermobed (same_results.sh, ellipsoids_vs.sh).
# build_versions BASE DIR: builds the git revision BASE in a worktree DIR/base and the working tree,
# and copies their binaries to DIR/thermobed-base and DIR/thermobed-new; the caller removes the
# worktree (git worktree remove --force DIR/base). The base gets a target folder of its own
# (BASE_TARGET_DIR, default CARGO_TARGET_DIR-base; the first build there is a full one): cargo names
# a workspace's artifacts alike whatever folder the sources are in, so a build of the base in the
# shared folder can leave the working tree's build looking fresh, and both binaries would then be
# the base.
build_versions() {
  local base=$1 dir=$2
  local target=${CARGO_TARGET_DIR:-$PWD/target}
  local base_target=${BASE_TARGET_DIR:-$target-base}
  git worktree add -q --detach "$dir/base" "$base"
  echo "building $base ..."
  (cd "$dir/base" && CARGO_TARGET_DIR=$base_target cargo build --release -q --bin thermobed)
  cp "$base_target/release/thermobed" "$dir/thermobed-base"
  echo "building the working tree ..."
  CARGO_TARGET_DIR=$target cargo build --release -q --bin thermobed
  cp "$target/release/thermobed" "$dir/thermobed-new"
}
