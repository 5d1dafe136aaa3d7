#!/usr/bin/env bash
# The colour noise of the quick `ad` runs, re-decided on the development split (issue 26,
# item 3): GarmNet-B (A.D.) trained on the development bundle of model-size.sh (2730
# training images, 300 development images; the 300 validation images Table 1 scores are
# not in it), balanced and with Gaussian noise 10 as configs/quick.pipeline.json, and
# three colour noises: none, the HSV hue rotation (10 degrees), and the original code's
# per-channel RGB offsets (10 on 0-255).
#
#   configs/experiments/model-size.sh   # first: the data (its step 1)
#   CONFIG=configs/quick.json configs/experiments/colour-noise.sh
#
# Results and the decision: configs/README.md, "Colour noise, re-decided on the
# development split". Needs target/release and writes under $WORK.
set -euo pipefail
cd "$(dirname "$0")/../.."
B=${B:-target/release}
WORK=${WORK:-/tmp/model-size}
CONFIG=${CONFIG:-configs/quick.json}
SIZE=${SIZE:-128}
declare -A HUE=([none]="--hue-mode hsv --hue-sigma 0" [hsv]="--hue-mode hsv --hue-sigma 10"
    [offset]="--hue-mode channel-offset --hue-sigma 10")
for v in none hsv offset; do
    [ -d "$WORK/dev$SIZE-ad-$v" ] || $B/garm-data augment "$WORK/dev$SIZE" \
        --out "$WORK/dev$SIZE-ad-$v" --balance auto --noise-sigma 10 ${HUE[$v]} --seed 0
done
train() { # VARIANT
    local out="$WORK/ad-$1"
    [ -f "$out/model.bpk" ] && return 0
    rm -rf "$out"
    $B/garm --threads 1 train --data "$WORK/dev$SIZE-ad-$1" --ablation ad --config "$CONFIG" \
        --out "$out" --seed 0 --quiet > "$out.log" 2>&1
}
export -f train; export B WORK CONFIG SIZE
printf '%s\n' none hsv offset | xargs -P 2 -I{} bash -c 'train {}'
for v in none hsv offset; do echo "ad-$v: $(tail -1 "$WORK/ad-$v.log")"; done
