#!/usr/bin/env bash
# Table 2's gauges (or any [[post.gauge]]) of several runs side by side: each gauge's mean z_p
# over the mean window, in mm, from each run's post/gauges_mean.csv (sph-post writes it), and the
# change from the first run to each other. For a Froude sweep, which gauges grow with Fr
# (README, "Table 2's gauges over the coarse sweep").
#   cases/kcs/gauge_table.sh LABEL=OUT [LABEL=OUT ...]
# LABEL: a column title (Fr 0.35); OUT: a run's output folder (the one that holds post/).
# Prints a Markdown table. The runs must share their gauges (name and position, in order).
set -euo pipefail
if [ $# -lt 1 ]; then
  sed -n 2,8p "$0" >&2
  exit 2
fi
files=() labels=()
for a in "$@"; do
  [[ "$a" == *=* ]] || { echo "$0: '$a': give LABEL=OUT" >&2; exit 2; }
  f=${a#*=}/post/gauges_mean.csv
  [ -s "$f" ] || { echo "$0: $f: no such file or empty (run sph-post on ${a#*=} first)" >&2; exit 1; }
  files+=("$f") labels+=("${a%%=*}")
done
# One awk over all the files: rows keyed by gauge; a run whose gauges differ from the first's
# (name or position) stops the table with the file that differs.
awk -F, -v labels="$(IFS='|'; echo "${labels[*]}")" '
  function check_count() { # the file just read has as many gauges as the first (mawk: no ENDFILE)
    if (run > 1 && n != rows) {
      printf "%s: %d gauges where %s has %d\n", file[run], n, file[1], rows > "/dev/stderr"
      bad = 1; exit 1
    }
  }
  FNR == 1 { check_count(); ++run; file[run] = FILENAME; n = 0 }
  /^#/ || $1 == "gauge" { next }
  {
    ++n
    key = $1 "," $2 "," $3
    if (run == 1) { name[n] = $1; where[n] = $2 ", " $3; keys[n] = key; rows = n }
    else if (n > rows || keys[n] != key) {
      printf "%s: gauge %s at (%s, %s) where %s has %s\n", FILENAME, $1, $2, $3, file[1],
             (n > rows ? "no more gauges" : keys[n]) > "/dev/stderr"
      bad = 1; exit 1
    }
    mean[run, n] = ($4 ~ /^[-+]?[0-9.]/) ? 1000 * $4 : "" # nan: never wet in the window
  }
  END {
    if (bad) exit 1
    check_count()
    split(labels, lab, "|")
    printf "| gauge | x_p, y_p [m] |"
    for (r = 1; r <= run; ++r) printf " %s [mm] |", lab[r]
    for (r = 2; r <= run; ++r) printf " %s less %s |", lab[r], lab[1]
    printf "\n|---|---|"
    for (r = 1; r < 2 * run; ++r) printf "---|"
    printf "\n"
    for (k = 1; k <= rows; ++k) {
      printf "| %s | %s |", name[k], where[k]
      for (r = 1; r <= run; ++r)
        printf (mean[r, k] == "" ? " dry |" : " %.1f |"), mean[r, k]
      for (r = 2; r <= run; ++r)
        if (mean[r, k] == "" || mean[1, k] == "") printf " |"
        else printf " %+.1f |", mean[r, k] - mean[1, k]
      printf "\n"
    }
  }' "${files[@]}"
