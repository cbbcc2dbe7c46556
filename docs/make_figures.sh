#!/usr/bin/env bash
# Regenerates the figures the README shows (docs/figures/*.png, committed on purpose):
# the paper's Figs. 4-7, the two outcome maps, and a browser screenshot of the Fig. 7
# animation. Run from the repository root:  bash docs/make_figures.sh
set -euo pipefail
out=docs/figures
mkdir -p "$out"
flexctrl reproduce --out "$out" --html
flexctrl map beta-max --out "$out"
flexctrl map push --out "$out"
for run in fig6 fig7; do
    chromium --headless --no-sandbox --disable-gpu --disable-quic --no-first-run \
        --disable-background-networking --disable-component-update --disable-sync \
        --user-data-dir="$(mktemp -d)" --window-size=900,650 --virtual-time-budget=5000 \
        --screenshot="$out/meshcat_$run.png" "file://$PWD/$out/$run.html" 2>/dev/null
done
# Your robot: the Panda on a 6-DOF mount (README "Your robot"), its figure and a screenshot.
flexctrl run panda-6dof --out "$out"
flexctrl view "$out/panda_6dof.npz" --no-wait --html "$out/panda_6dof.html"
chromium --headless --no-sandbox --disable-gpu --disable-quic --no-first-run \
    --disable-background-networking --disable-component-update --disable-sync \
    --user-data-dir="$(mktemp -d)" --window-size=900,650 --virtual-time-budget=6000 \
    --screenshot="$out/meshcat_panda_6dof.png" "file://$PWD/$out/panda_6dof.html" 2>/dev/null
rm -f "$out"/*.npz "$out"/*.html "$out"/*.metrics.json   # data stays out of git
echo "wrote $(ls "$out")"
# The comparison of all controllers (README "Studies"): one map per question.
flexctrl compare --out "$out/compare" --no-progress >/dev/null
for q in push thresholds model-error noise; do cp "$out/compare/compare-$q/compare-$q.png" "$out/"; done
rm -rf "$out/compare"
