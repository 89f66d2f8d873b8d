#!/usr/bin/env bash
# Generation throughput of one process (1 and 2 threads) against the Ray driver (1 and 2
# CPUs, 8 shards), the merge alone, the bytes of parts and atlas, and that every result is
# the same atlas. Needs a release build and Ray (PYTHON: a python with ray installed).
#   scripts/scale_bench.sh [N] [WORKDIR]
set -euo pipefail
cd "$(dirname "$0")/.."
B=$PWD/target/release/linksmith
PY=${PYTHON:-python3}
export PYTHONPATH=$PWD/scale RAY_USAGE_STATS_ENABLED=0
N=${1:-200000}
R=${2:-$(mktemp -d)}
mkdir -p "$R"
t() { local s=$(date +%s.%N); "$@" > $R/last.out 2>$R/last.err; local e=$(date +%s.%N); echo "$(echo "$e - $s" | bc)"; }
echo "single_1thread $(t $B atlas generate --count $N --seed 0 --threads 1 --out $R/s1)"
echo "single_2threads $(t $B atlas generate --count $N --seed 0 --threads 2 --out $R/s2)"
echo "ray_1cpu_8shards $(t $PY -m linksmith_scale atlas --count $N --seed 0 --shards 8 --num-cpus 1 --out $R/r1 --keep-parts --bin $B)"
echo "ray_2cpu_8shards $(t $PY -m linksmith_scale atlas --count $N --seed 0 --shards 8 --num-cpus 2 --out $R/r2 --bin $B)"
echo "merge_only $(t $B atlas merge $R/r1.parts/part-* --out $R/m)"
du -sb $R/r1.parts | awk '{print "parts_bytes", $1}'
du -sb $R/s1/shards | awk '{print "atlas_bytes", $1}'
grep -o '"chunks_from_parts": [0-9]*' $R/last.out || true
for d in s2 r1 r2 m; do diff -r -q $R/s1 $R/$d > /dev/null && echo "$d identical to s1" || echo "$d DIFFERS"; done
