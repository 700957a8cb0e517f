#!/usr/bin/env bash
# A run of a KCS scene read on two lines of extra sph-post gauges (Eq. 7) through Table 2's first
# gauges, 0.05 m apart: A00-A12 on y_p = 0.188 m (WG1's) from x_p = -0.3 to 0.3 m, B00-B46 on
# y_p = 0.607 m (WG2's) from x_p = -0.3 to 2.0 m (A06 and B06 are WG1 and WG2). They show where
# gauges 1 to 3 stand on the bow wave (README, "Where gauges 1 to 3 stand on the bow wave").
#   cases/kcs/gauge_lines.sh SCENE.toml RUN OUT
# SCENE: the run's case file; RUN: its snapshot folder; OUT: where post/gauges.csv and
# gauges_mean.csv go (the means are also printed). The lines are appended to a copy of SCENE
# (its [post] table comes last in every KCS scene), so the scene itself is not copied here.
set -euo pipefail
if [ $# -ne 3 ]; then
  sed -n 2,9p "$0" >&2
  exit 2
fi
scene=$1 run=$2 out=$3
bin=${SPH_BIN:-$(dirname "$0")/../../build/bin}
[ -f "$scene" ] || { echo "$0: $scene: no such case file" >&2; exit 1; }
case_file=$(mktemp --suffix=.toml)
trap 'rm -f "$case_file"' EXIT
{
  cat "$scene"
  echo
  line() { # name prefix, first index, last index, y_p, group
    for k in $(seq "$2" "$3"); do
      printf "[[post.gauge]]\nname = '%s%02d'\nposition = [%.3f, %s]\ngroup = '%s'\n" \
        "$1" $((k + 6)) "$(awk "BEGIN { print 0.05 * $k }")" "$4" "$5"
    done
  }
  line A -6 6 0.188 line_y0188
  line B -6 40 0.607 line_y0607
} > "$case_file"
"$bin/sph-post" "$case_file" --out "$out" --run "$run" --products gauges
