#!/bin/sh
# `make demo`: checks, prints the equations of, simulates and draws each bundled model, leaving
# the CSV files and the SVG drawings in OUTDIR. Models not there (yet) are skipped.
#
#   scripts/demo.sh BOND OUTDIR T_END MODEL[:T]...
#
# A model may carry its own end time (graphs/fig4.xml:30). A model with a `distance` output
# (the Fig. 4 closed loop) also says how far the board travelled.
set -eu
bond=$1 outdir=$2 t_end=$3
shift 3
mkdir -p "$outdir"
written="" drawn=""
for item in "$@"; do
    model=${item%%:*}
    t_model=$t_end
    [ "$item" != "$model" ] && t_model=${item#*:}
    if [ ! -f "$model" ]; then
        echo "demo: $model is not there; skipped"
        continue
    fi
    name=$(basename "$model" .xml)
    echo "== $model: causality"
    "$bond" check "$model"
    echo "== $model: equations"
    "$bond" equations "$model"
    echo "== $model: simulate -t $t_model"
    "$bond" simulate "$model" -t "$t_model" -q -o "$outdir/$name.csv"
    travelled=$(awk -F, 'NR == 1 { for (i = 1; i <= NF; i++) if ($i == "distance") c = i }
                         END { if (c) printf "%.3f", $c }' "$outdir/$name.csv")
    [ -n "$travelled" ] && echo "demo: $name: the board travelled $travelled m in $t_model s"
    echo "== $model: render"
    "$bond" render "$model" -o "$outdir/$name.svg"
    written="$written $outdir/$name.csv"
    drawn="$drawn $outdir/$name.svg"
done
if [ -n "$written" ]; then
    echo "demo: results (CSV: t, states, signals, H and the energy audit) in:$written"
    echo "demo: drawings (SVG) in:$drawn"
else
    echo "demo: no models to run"
fi
