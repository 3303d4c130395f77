#!/bin/sh
# The sweep's part of `make bench` (bench/run calls it), on Fig. 4 (30 s runs), measured in the
# same run as its baselines:
#   - throughput: a 6 x 8 grid over kw and a (48 runs) at -j 1 and -j 2, runs per second;
#   - the cost of a run inside the sweep against one bond simulate: sweeps of 16 and 64 runs
#     that are all the file's own run (kw = 2, its value), so that the difference of their
#     times over 48 is what one more run costs, without the sweep's start (the load and
#     compile, once); against it, bond simulate's solve of the same run (its --timings
#     "simulate" stage). The per-run overhead (setting the parameters, reading the metrics,
#     writing the row) is to stay below 10% of a run.
#
#   bench/sweep.sh BOND MODEL     (BENCH_REPS: the median of that many; default 3)
set -eu
bond=$1 model=$2
reps=${BENCH_REPS:-3}
metric="--metric d=final(distance) -q -o /dev/null"

now() { date +%s.%N; }
median() { sort -g | awk '{ v[NR] = $1 } END { print v[int((NR + 1) / 2)] }'; }
# the median wall time of "bond sweep MODEL -t 30 ARGS..."
timed() {
    i=0
    while [ $i -lt "$reps" ]; do
        start=$(now)
        # shellcheck disable=SC2086
        "$bond" sweep "$model" -t 30 "$@" $metric
        end=$(now)
        echo "$start $end" | awk '{ print $2 - $1 }'
        i=$((i + 1))
    done | median
}

# once first: the native kernels' cache filled, as after any sweep's first run
timed --grid kw=2:2:2 -j 1 > /dev/null
one=$(timed --grid kw=0.5:4:8 --grid a=0.25:1.5:6 -j 1)
two=$(timed --grid kw=0.5:4:8 --grid a=0.25:1.5:6 -j 2)
small=$(timed --grid kw=2:2:16 -j 1)
large=$(timed --grid kw=2:2:64 -j 1)
solve=$(i=0; while [ $i -lt "$reps" ]; do
            "$bond" simulate "$model" -t 30 -q --timings -o /dev/null 2>&1 |
                awk '$1 == "timing" && $2 == "simulate" { print $3 }'
            i=$((i + 1))
        done | median)
echo
echo "sweep: Fig. 4, runs of 30 s (medians of $reps)"
awk -v one="$one" -v two="$two" -v small="$small" -v large="$large" -v solve="$solve" 'BEGIN {
    runs = 48
    printf "| grid kw x a, 48 runs | s | runs/s |\n|---|---|---|\n"
    printf "| -j 1 | %.3f | %.1f |\n| -j 2 | %.3f | %.1f (%.2fx) |\n", one, runs / one, two,
        runs / two, one / two
    per_run = (large - small) / 48
    overhead = per_run / solve - 1
    printf "one more run in the sweep %.2f ms (64 runs %.3f s, 16 runs %.3f s); bond simulate'\''s " \
        "solve of the same run %.2f ms: overhead %+.0f%% (target < 10%%: %s)\n", 1000 * per_run,
        large, small, 1000 * solve, 100 * overhead, overhead < 0.10 ? "met" : "NOT MET"
}'
