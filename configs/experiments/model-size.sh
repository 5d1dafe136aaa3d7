#!/usr/bin/env bash
# The quick model chosen for its budget (issue 26, item 3): base width {16, 24, 32} x input
# {128, 160}, each trained as GarmNet (`base`, seed 0) for as many epochs as one seed of
# the whole quick reproduction (four ablations, two one-thread runs at a time) affords in
# its 30-minute budget on 2 cores, and scored on a development split carved from the
# training images: the 300 validation images that Table 1 scores are not in it.
#
#   configs/experiments/model-size.sh            # the data, then the six runs
#   BENCH=1 configs/experiments/model-size.sh    # also re-measure the training speed
#
# Results and the decision: configs/README.md, "The quick model chosen for its budget".
# Needs target/release (cargo build --release) and python3; writes under $WORK.
set -euo pipefail
cd "$(dirname "$0")/../.."
B=${B:-target/release}
WORK=${WORK:-/tmp/model-size}
mkdir -p "$WORK"

# 1. The quick reproduction's data (configs/quick.pipeline.json), imported at both sizes,
#    split as the reproduction splits it, then the development bundle: 300 of the 3030
#    training images in the validation role, the other 2730 to train on.
[ -d "$WORK/ctu" ] || $B/garm-data synth --out "$WORK/ctu" --count 3330 --seed 0 \
    --width 1280 --height 1024 --garments-per-class 4 --folded-share 0.3844
for size in 128 160; do
    if ! [ -d "$WORK/bundle$size" ]; then
        $B/garm-data import --ctu "$WORK/ctu" --out "$WORK/bundle$size" --size $size
        $B/garm-data split "$WORK/bundle$size" --val 300 --seed 0 --stratify
    fi
    [ -d "$WORK/dev$size" ] || $B/garm-data dev "$WORK/bundle$size" --out "$WORK/dev$size" \
        --count 300 --seed 0
done

# 2. The candidates: quick.json with another width and input size; the landmark box is the
#    paper's 26 px scaled to the input.
config() { # WIDTH SIZE EPOCHS OUT
    python3 - "$@" <<'PY'
import json, sys
w, s, e, out = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
c = json.load(open("configs/quick.json"))
c["model"]["trunk"]["base_width"] = w
c["model"]["image_size"] = s
c["model"]["landmark_box_px"] = 26 * s / 224
c["epochs"] = e
json.dump(c, open(out, "w"), indent=2)
PY
}

# 3. Training speed, one thread (the reproduction runs two one-thread runs side by side).
if [ "${BENCH:-0}" = 1 ]; then
    for w in 16 24 32; do for s in 128 160; do
        config $w $s 1 "$WORK/bench-w$w-s$s.json"
        echo "w$w s$s: $($B/garm --threads 1 bench train --config "$WORK/bench-w$w-s$s.json" \
            --batch 16 --steps 20 2>/dev/null | grep -E 'train' | head -1)"
    done; done
fi

# 4. Epochs per candidate: one seed of the reproduction trains base, sc and bridge on the
#    3030 training images and ad on its 9147 balanced ones, 18237 images an epoch, in two
#    one-thread streams. At 75 % of step 3's speed (validation, batch building; the 14.0-min
#    seed of 2026-12-18 ran its streams at about 160 img/s) epochs = 0.1 x step 3's img/s
#    costs 20.3 min of training, which leaves the data stages (2.5 min) and a margin of
#    1.3x for a slower machine inside the 30 minutes. Measured 2026-12-20 (AMD EPYC, 2
#    cores, two benches side by side): 223, 135, 141, 86, 84, 54 img/s in the order below.
declare -A EPOCHS=([w16-s128]=22 [w16-s160]=13 [w24-s128]=14 [w24-s160]=9 [w32-s128]=8 [w32-s160]=5)
run() { # NAME: w<width>-s<size>
    local name=$1 w=${1#w}; w=${w%%-*}; local s=${1##*-s}
    config "$w" "$s" "${EPOCHS[$name]}" "$WORK/$name.json"
    [ -f "$WORK/$name/model.bpk" ] && return 0
    rm -rf "$WORK/$name"
    $B/garm --threads 1 train --data "$WORK/dev$s" --ablation base --config "$WORK/$name.json" \
        --out "$WORK/$name" --seed 0 --quiet > "$WORK/$name.log" 2>&1
}
export -f run config; export B WORK; export EPOCHS_DECL="$(declare -p EPOCHS)"
# Two runs at a time, each on one thread, as the reproduction trains.
printf '%s\n' w16-s128 w16-s160 w24-s128 w24-s160 w32-s128 w32-s160 |
    xargs -P 2 -I{} bash -c 'eval "$EPOCHS_DECL"; run {}'
for name in w16-s128 w16-s160 w24-s128 w24-s160 w32-s128 w32-s160; do
    echo "$name (${EPOCHS[$name]} epochs): $(tail -1 "$WORK/$name.log")"
done
