#!/usr/bin/env bash
# Levers at equal cost (issue 26): the quick profile with one training choice changed,
# each trained as GarmNet (`base`, seed 0, one thread) for the profile's epochs on the
# development bundle of model-size.sh (2730 training images, 300 development images; the
# 300 validation images Table 1 scores are not in it). None of these changes the cost of
# a step by more than the batch layout does, so each competes inside the same budget.
#
#   configs/experiments/model-size.sh                 # first: the data (its step 1)
#   configs/experiments/levers.sh                     # every variant below
#   VARIANTS="bg40 b8" configs/experiments/levers.sh  # some of them
#
# Results and the decision: configs/README.md, "Levers at equal cost". Needs
# target/release and python3; writes under $WORK. JOBS runs at a time (default 1).
set -euo pipefail
cd "$(dirname "$0")/../.."
B=${B:-target/release}
WORK=${WORK:-/tmp/model-size}
JOBS=${JOBS:-1}
ABLATION=${ABLATION:-base}
DATA="$WORK/dev128"
VARIANTS=${VARIANTS:-"none bg40 bg5 b8 lr4e-3 cls2"}
[ -d "$DATA" ] || { echo "error: no development bundle: run model-size.sh first: $DATA" >&2; exit 1; }

# One config per variant: configs/quick.json with one change.
python3 - "$WORK" $VARIANTS <<'PY'
import json, sys
work, names = sys.argv[1], sys.argv[2:]
def patch(c, name):
    for part in name.split("+"):        # "cls2+bg5": both changes
        if part == "none":              # the profile as committed: the baseline here
            pass
        elif part.startswith("bg"):     # N background anchors per image in the class loss (paper: 10)
            c["background_per_image"] = int(part[2:])
        elif part.startswith("b"):      # batch N (b8: twice the steps for the same images)
            c["batch_size"] = int(part[1:])
        elif part.startswith("lr"):
            c["optimizer"]["learning_rate"] = float(part[2:])
        elif part.startswith("cls"):    # landmark class loss weighted N times
            c["loss"]["landmark_cls"] = float(part[3:])
        elif part.startswith("off"):    # landmark offset loss weighted N times
            c["loss"]["landmark_offset"] = float(part[3:])
        elif part.startswith("df"):     # N landmark detector filters (the profile: 64)
            c["model"]["detector_filters"] = int(part[2:])
        elif part.startswith("fin"):    # cosine decay to N times the learning rate
            c["lr_schedule"]["final_fraction"] = float(part[3:])
        else:
            sys.exit(f"error: unknown variant {part}")
for name in names:
    c = json.load(open("configs/quick.json"))
    patch(c, name)
    json.dump(c, open(f"{work}/lever-{name}.json", "w"), indent=2)
PY

train() { # VARIANT
    local out="$WORK/$ABLATION-$1"
    [ -f "$out/model.bpk" ] && return 0
    rm -rf "$out"
    $B/garm --threads 1 train --data "$DATA" --ablation "$ABLATION" \
        --config "$WORK/lever-$1.json" --out "$out" --seed 0 --quiet > "$out.log" 2>&1
}
export -f train; export B WORK DATA ABLATION
printf '%s\n' $VARIANTS | xargs -P "$JOBS" -I{} bash -c 'train {}'
for v in $VARIANTS; do
    echo "$ABLATION $v: $(grep -E "epoch [0-9]+/[0-9]+:" "$WORK/$ABLATION-$v.log" | tail -1)"
    echo "  $(grep -E " in [0-9.]+ s " "$WORK/$ABLATION-$v.log" | tail -1)"
done
