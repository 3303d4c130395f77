#!/bin/sh
# `make demo`: checks, prints the equations of, and simulates each bundled model, leaving the
# CSV files in OUTDIR. Models not there (yet) are skipped.
#
#   scripts/demo.sh BOND OUTDIR T_END MODEL...
set -eu
bond=$1 outdir=$2 t_end=$3
shift 3
mkdir -p "$outdir"
written=""
for model in "$@"; do
    if [ ! -f "$model" ]; then
        echo "demo: $model is not there; skipped"
        continue
    fi
    name=$(basename "$model" .xml)
    echo "== $model: causality"
    "$bond" check "$model"
    echo "== $model: equations"
    "$bond" equations "$model"
    echo "== $model: simulate -t $t_end"
    "$bond" simulate "$model" -t "$t_end" -q -o "$outdir/$name.csv"
    written="$written $outdir/$name.csv"
    echo
done
if [ -n "$written" ]; then
    echo "demo: results (CSV: t, states, signals, H) in:$written"
else
    echo "demo: no models to run"
fi
