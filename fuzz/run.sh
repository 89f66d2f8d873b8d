#!/usr/bin/env bash
# Runs every LinkSmith fuzz target for SECONDS_PER_TARGET (default 600) seconds, one after
# another. Corpora live in fuzz/corpus/TARGET/ (seeded from fuzz/seeds/TARGET/), crashes in
# fuzz/artifacts/TARGET/. Needs `cargo install cargo-fuzz` and a nightly toolchain.
#
#   fuzz/run.sh            # 10 minutes per target
#   fuzz/run.sh 120        # 2 minutes per target
#   TARGETS="curve_svg" fuzz/run.sh 60
set -u
cd "$(dirname "$0")"
SECONDS_PER_TARGET="${1:-600}"
TARGETS="${TARGETS:-curve_csv curve_json curve_svg mechanism_json npy_links atlas_manifest}"
JOBS="${JOBS:-1}"
parallel=()
[ "$JOBS" -gt 1 ] && parallel=(-jobs="$JOBS" -workers="$JOBS")

# -a: debug assertions (integer overflow checks included), as in the debug CLI.
cargo +nightly fuzz build -a || exit 1

status=0
for target in $TARGETS; do
    mkdir -p "corpus/$target" "artifacts/$target"
    seeds=()
    [ -d "seeds/$target" ] && seeds=("seeds/$target")
    echo "=== $target: ${SECONDS_PER_TARGET}s ==="
    cargo +nightly fuzz run -a "$target" "corpus/$target" "${seeds[@]}" -- \
        -max_total_time="$SECONDS_PER_TARGET" \
        -timeout=10 -rss_limit_mb=2048 -max_len=32768 "${parallel[@]}" \
        -print_final_stats=1 \
        -artifact_prefix="artifacts/$target/" 2>&1 | tee "artifacts/$target.log" | grep -E "^#[0-9]+.*(DONE|pulse)|stat::|ERROR|SUMMARY|panicked|Test unit written" 
    rc=${PIPESTATUS[0]}
    if [ "$rc" -ne 0 ]; then
        echo "!!! $target exited $rc: see artifacts/$target/ and artifacts/$target.log"
        status=1
    fi
done
ls -la artifacts/*/ 2>/dev/null | grep -E "crash-|oom-|timeout-|slow-unit-" || echo "no crashes"
exit $status
