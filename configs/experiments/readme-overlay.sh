#!/usr/bin/env bash
# The README's overlay (docs/overlay-per-class.png): the long-sleeved T-shirt cloA00005 of
# issue 31, one of the 300 validation images of the quick reproduction (never trained on),
# imported at 320 px and predicted by the reproduction's seed-0 GarmNet-B (A.D.) run,
# decoded one point per landmark (--decode per-class) with short keys (--labels short).
#
#   cargo xtask reproduce             # trains runs/quick/ad-s0 (its weights stay there)
#   configs/experiments/readme-overlay.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
B=${B:-target/release}
QUICK=${QUICK:-runs/quick}
RUN=${RUN:-$QUICK/ad-s0}
[ -f "$RUN/model.bpk" ] || { echo "error: no trained run: $RUN (run cargo xtask reproduce first)" >&2; exit 1; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
mkdir "$tmp/ctu"
cp "$QUICK"/data/ctu/FlatAndWrinkled/clo?00005.* "$tmp/ctu/"
$B/garm-data import --ctu "$tmp/ctu" --out "$tmp/b320" --size 320 > /dev/null
$B/garm predict --run "$RUN" "$tmp/b320/images/cloA00005.png" --decode per-class \
    --labels short --overlay "$tmp/overlay" --out "$tmp/pred.json"
cp "$tmp/overlay/cloA00005.png" docs/overlay-per-class.png
echo "wrote docs/overlay-per-class.png"
