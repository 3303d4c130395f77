#!/bin/sh
# `make demo`: checks, prints the equations of, simulates and draws each bundled model, leaving
# the CSV files and the SVG drawings in OUTDIR. Models not there (yet) are skipped.
#
#   scripts/demo.sh BOND OUTDIR T_END MODEL...
set -eu
bond=$1 outdir=$2 t_end=$3
shift 3
mkdir -p "$outdir"
written="" drawn=""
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
    echo "== $model: render"
    "$bond" render "$model" -o "$outdir/$name.svg"
    written="$written $outdir/$name.csv"
    drawn="$drawn $outdir/$name.svg"
    echo
done
if [ -n "$written" ]; then
    echo "demo: results (CSV: t, states, signals, H) in:$written"
    echo "demo: drawings (SVG) in:$drawn"
else
    echo "demo: no models to run"
fi
