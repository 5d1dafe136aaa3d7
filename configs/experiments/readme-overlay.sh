#!/usr/bin/env bash
# The README's overlay (docs/overlay-per-class.png): the long-sleeved T-shirt cloA00005 of
# issue 31, one of the 300 validation images (never trained on, never in the development
# bundle), imported at 320 px as the model would see it and predicted by the levers' `base`
# run (levers.sh, variant `none`: the quick profile trained on the development bundle),
# decoded one point per landmark (--decode per-class) with short keys (--labels short).
#
#   configs/experiments/model-size.sh step 1, then VARIANTS=none configs/experiments/levers.sh
#   configs/experiments/readme-overlay.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
B=${B:-target/release}
WORK=${WORK:-/tmp/model-size}
RUN="$WORK/base-none"
[ -f "$RUN/model.bpk" ] || { echo "error: no trained run: $RUN (run levers.sh first)" >&2; exit 1; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
mkdir "$tmp/ctu"
cp "$WORK"/ctu/FlatAndWrinkled/clo?00005.* "$tmp/ctu/"
$B/garm-data import --ctu "$tmp/ctu" --out "$tmp/b320" --size 320 > /dev/null
$B/garm predict --run "$RUN" "$tmp/b320/images/cloA00005.png" --decode per-class \
    --labels short --overlay "$tmp/overlay" --out "$tmp/pred.json"
cp "$tmp/overlay/cloA00005.png" docs/overlay-per-class.png
echo "wrote docs/overlay-per-class.png"
