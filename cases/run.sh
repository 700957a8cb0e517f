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
# The pipeline run again fills the tank again, so the run starts a new series (--overwrite)
# unless it is told to go on with --resume.
fresh=(--overwrite)
for a in "$@"; do
  [ "$a" = --resume ] && fresh=()
done
"$bin/kcs-prep" "$case_file" --out "$out"
"$bin/sph-run" "$case_file" --out "$out" "${fresh[@]}" "$@"
"$bin/sph-post" "$case_file" --out "$out"
echo
echo "ParaView: open $out/snapshots.xdmf (raw particles over time) and the products in $out/post/"
echo "  (*.pvd series: free surface, slices, particles; *.vti: mean wave height; $out/hull.vtk: the"
echo "  hull as placed, when the scene has one)"
echo "PNG plots: $(ls "$out"/post/*.png 2>/dev/null | tr '\n' ' ')"
echo "logs: $out/monitors.csv (probes, gauges, hull force, open-boundary mass), $out/post/*.csv"
