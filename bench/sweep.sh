#!/bin/sh
# The sweep's part of `make bench` (bench/run calls it): Fig. 4 over a grid of 48 runs of 30 s,
# its throughput at -j 1 and -j 2, and the cost of a run inside the sweep against the solve of
# one run in bond simulate (its --timings "simulate" stage, the integration alone), measured in
# the same run. The per-run overhead of the sweep (loading nothing again, but setting the
# parameters, reading the metrics, writing the row) is to stay below 10% of a run.
#
#   bench/sweep.sh BOND MODEL     (BENCH_REPS: the median of that many; default 3)
set -eu
bond=$1 model=$2
reps=${BENCH_REPS:-3}
args="$model -t 30 --grid kw=0.5:4:8 --grid a=0.25:1.5:6 --metric d=final(distance) -q -o /dev/null"
runs=48

now() { date +%s.%N; }
median() { sort -g | awk '{ v[NR] = $1 } END { print v[int((NR + 1) / 2)] }'; }

# once first: the native kernels' cache filled, as in any sweep after its first run
# shellcheck disable=SC2086
"$bond" sweep $args -j 1
seconds_at() {
    i=0
    while [ $i -lt "$reps" ]; do
        start=$(now)
        # shellcheck disable=SC2086
        "$bond" sweep $args -j "$1"
        end=$(now)
        echo "$start $end" | awk '{ print $2 - $1 }'
        i=$((i + 1))
    done | median
}
one=$(seconds_at 1)
two=$(seconds_at 2)
solve=$(i=0; while [ $i -lt "$reps" ]; do
            "$bond" simulate "$model" -t 30 -q --timings -o /dev/null 2>&1 |
                awk '$1 == "timing" && $2 == "simulate" { print $3 }'
            i=$((i + 1))
        done | median)
echo
echo "sweep: Fig. 4, $runs runs of 30 s (median of $reps)"
awk -v one="$one" -v two="$two" -v solve="$solve" -v runs="$runs" 'BEGIN {
    per_run = one / runs
    overhead = per_run / solve - 1
    printf "| -j | s | runs/s |\n|---|---|---|\n"
    printf "| 1 | %.3f | %.1f |\n| 2 | %.3f | %.1f (%.2fx) |\n", one, runs / one, two, runs / two, one / two
    printf "a run in the sweep %.2f ms, bond simulate'\''s solve of one %.2f ms: overhead %.0f%% ", \
        1000 * per_run, 1000 * solve, 100 * overhead
    printf "(target < 10%%: %s)\n", overhead < 0.10 ? "met" : "NOT MET"
}'
