#!/bin/sh
# `make demo`'s parameter study: Fig. 4's controller gains k_w and a, over a grid, for the
# distance the board travels in 30 s. Prints the table's head and the gains that travel
# farthest, and leaves the table and its heat map in OUTDIR.
#
#   scripts/demo_sweep.sh BOND OUTDIR MODEL
set -eu
bond=$1 outdir=$2 model=$3
[ -f "$model" ] || { echo "demo: $model is not there; the sweep is skipped"; exit 0; }
mkdir -p "$outdir"
table=$outdir/fig4-sweep.csv
echo "== $model: sweep over kw and a, -t 30"
"$bond" sweep "$model" -t 30 --grid kw=0.5:4:8 --grid a=0.25:1.5:6 \
    --metric "distance=final(distance)" --metric "peak_alpha1=max(abs(board.alpha1))" \
    -q -o "$table" --plot "$outdir/fig4-sweep.png"
head -4 "$table"
echo "..."
echo "demo: the gains that travel farthest in 30 s:"
# column 4 is the distance; failed runs (status not ok) are left out
awk -F, 'NR > 1 && $6 == "ok"' "$table" | sort -t, -k4,4 -g -r | head -3 |
    awk -F, '{ printf "  kw = %s, a = %s: %.3f m\n", $2, $3, $4 }'
echo "demo: the sweep's table in $table, its heat map in $outdir/fig4-sweep.png"
