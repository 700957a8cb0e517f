#!/usr/bin/env bash
# Velocity slices of two runs side by side (paper Section 4.1, Fig. 5: with and without the
# Eq. 6 negative-pressure treatment), from the slice data sph-post keeps beside its .vti files.
#   cases/kcs/compare_slices.sh RUN_A RUN_B OUT.png [SLICE] [SNAPSHOT] [LABEL_A] [LABEL_B]
# RUN_A/B: the --out folders of two runs (their post/slices/ are read); SLICE: the index of the
# plane in [post] slice_x (0); SNAPSHOT: the snapshot number, e.g. 000020 (default: the last one
# both runs have). Rows: the runs; columns: u, v, w [m/s] on one colour scale per column.
set -euo pipefail
if [ $# -lt 3 ]; then
  sed -n 2,8p "$0" >&2
  exit 2
fi
a=$1 b=$2 png=$3 q=${4:-0} num=${5:-} la=${6:-$(basename "$1")} lb=${7:-$(basename "$2")}
for r in "$a" "$b"; do
  if ! ls "$r"/post/slices/slice_"$q"_*.dat > /dev/null 2>&1; then
    echo "$0: no slice data in $r/post/slices/ (run sph-post with slices = true first)" >&2
    exit 1
  fi
done
if [ -z "$num" ]; then
  num=$(comm -12 <(ls "$a"/post/slices/ | sed -n "s/^slice_${q}_\([0-9]*\)\.dat$/\1/p" | sort) \
                 <(ls "$b"/post/slices/ | sed -n "s/^slice_${q}_\([0-9]*\)\.dat$/\1/p" | sort) | tail -1)
fi
fa=$a/post/slices/slice_${q}_$num.dat fb=$b/post/slices/slice_${q}_$num.dat
for f in "$fa" "$fb"; do
  [ -f "$f" ] || { echo "$0: $f: no such slice file" >&2; exit 1; }
done
gnuplot <<GP
set terminal pngcairo size 1500,800 noenhanced
set output '$png'
set size ratio -1
set autoscale xfix
set autoscale yfix
set palette rgb 33,13,10
set xtics 0.05 format '%.2f'
set ytics 0.05 format '%.2f'
set xlabel 'y / Lpp'
set ylabel 'z / Lpp'
set multiplot layout 2,3 title 'velocity slice $q, snapshot $num: $la (top) and $lb (bottom)'
do for [row=0:1] {
  do for [c=3:5] {
    stats '$fa' using c nooutput
    lo = STATS_min; hi = STATS_max
    stats '$fb' using c nooutput
    if (STATS_min < lo) { lo = STATS_min }
    if (STATS_max > hi) { hi = STATS_max }
    set cbrange [lo:hi]
    file = row == 0 ? '$fa' : '$fb'
    set title sprintf('%s: %s [m/s]', row == 0 ? '$la' : '$lb', c == 3 ? 'u' : c == 4 ? 'v' : 'w')
    plot file using 1:2:c with image notitle
  }
}
unset multiplot
GP
echo "$png"
