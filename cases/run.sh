#!/usr/bin/env bash
# Runs a scene end to end: kcs-prep, sph-run, sph-post.
#   cases/run.sh CASE.toml OUT_DIR [extra sph-run options]
set -euo pipefail
if [ $# -lt 2 ]; then
  echo "usage: $0 CASE.toml OUT_DIR [sph-run options]" >&2
  exit 2
fi
case_file=$1
out=$2
shift 2
bin=${SPH_BIN:-$(dirname "$0")/../build/bin}
"$bin/kcs-prep" "$case_file" --out "$out"
"$bin/sph-run" "$case_file" --out "$out" "$@"
"$bin/sph-post" "$case_file" --out "$out"
echo
echo "ParaView: open $out/snapshots.xdmf (particles over time); monitors: $out/monitors.csv;"
echo "summary per snapshot: $out/post/series_summary.csv"
