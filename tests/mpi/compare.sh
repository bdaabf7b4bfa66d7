#!/usr/bin/env bash
# A small tensile test on one process, then under mpirun on 1, 2 and 3
# ranks: every result file must be the same bytes (summary.json apart from
# its timing, command line and thread keys).
#   tests/mpi/compare.sh BUNDLE_TEST_BINARY_BUILT_WITH_MPI OUTPUT_FOLDER
set -euo pipefail
bin=$1
out=$2
cfg=tests/viewers/run.toml
mkdir -p "$out"
export RAYON_NUM_THREADS=1
"$bin" tension --preset small --config "$cfg" --out "$out/single" --force --quiet > /dev/null
for np in 1 2 3; do
    mpirun --allow-run-as-root --oversubscribe -x RAYON_NUM_THREADS -np "$np" \
        "$bin" tension --preset small --config "$cfg" --out "$out/np$np" --force --quiet > /dev/null
    (cd "$out/single" && find . -type f ! -name summary.json ! -name log.txt ! -name checkpoint.bin | sort) |
        while read -r f; do
            cmp "$out/single/$f" "$out/np$np/$f"
        done
    python3 - "$out/single/summary.json" "$out/np$np/summary.json" <<'PY'
import json, sys
skip = {"wall_seconds", "ms_per_step", "inherited_wall_seconds", "command_line", "threads"}
a, b = (json.load(open(p)) for p in sys.argv[1:])
diff = [k for k in set(a) | set(b) if k not in skip and a.get(k) != b.get(k)]
assert not diff, f"summary.json differs in {diff}"
PY
    echo "mpirun -np $np: every result file equals the single-process run's"
done
