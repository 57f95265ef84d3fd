#!/usr/bin/env bash
# Run the cargo-fuzz targets of fuzz/ for a given time each.
#
#   scripts/fuzz.sh TARGET SECONDS     one target: rules, agent_json, agent_binary or config
#   scripts/fuzz.sh all SECONDS        each target in turn
#
# Needs cargo-fuzz (`cargo install cargo-fuzz`) and nightly features: on a stable toolchain
# the script sets RUSTC_BOOTSTRAP=1. Each target starts from its seeds (fuzz/seeds/TARGET,
# plus rules/ for `rules` and docs/ablation/configs/ for `config`) and keeps what it finds
# in fuzz/corpus/TARGET (not committed). A crash, a run over 10 s (-timeout=10) or an
# allocation over 1 GB (-rss_limit_mb / -malloc_limit_mb) stops the run and leaves the input
# in fuzz/artifacts/TARGET. Extra arguments after SECONDS go to libFuzzer.
set -euo pipefail

TARGETS=(rules agent_json agent_binary config)
if [[ $# -lt 2 ]]; then
    echo "usage: $0 {${TARGETS[*]// /|}|all} SECONDS [libFuzzer options...]" >&2
    exit 2
fi
target=$1
seconds=$2
shift 2
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
export RUSTC_BOOTSTRAP=${RUSTC_BOOTSTRAP:-1}

seeds_of() {
    case $1 in
        rules) echo "fuzz/seeds/rules rules" ;;
        config) echo "docs/ablation/configs" ;;
        *) echo "fuzz/seeds/$1" ;;
    esac
}

run() {
    local t=$1
    shift
    mkdir -p "fuzz/corpus/$t" "fuzz/artifacts/$t"
    # shellcheck disable=SC2046
    cargo fuzz run --fuzz-dir fuzz "$t" "fuzz/corpus/$t" $(seeds_of "$t") -- \
        -max_total_time="$seconds" -timeout=10 -rss_limit_mb=1024 -malloc_limit_mb=1024 \
        -print_final_stats=1 "$@"
}

if [[ $target == all ]]; then
    for t in "${TARGETS[@]}"; do
        run "$t" "$@"
    done
else
    run "$target" "$@"
fi
