#!/usr/bin/env bash
# Issue 39: training-time augmentation with the new generator, decided on the development
# split. The quick reproduction's data (configs/quick.pipeline.json: 3330 photos, 128 px,
# 300 validation images split off as `cargo xtask reproduce` splits them), then its
# development bundle (300 of the 3030 training images in the validation role; the 300
# validation images Table 1 scores are not in it), then `base` and `bridge` (seed 0, one
# thread each, the quick profile's 22 epochs) with each variant:
#
#   none    configs/quick.json without its `train_augment` section (as before issue 39)
#   aug     the section's defaults (brightness, contrast and saturation 0.2, 1 in 20 grey,
#           blur 1 in 10)
#   strong  configs/quick.json as committed: the camera's and the room's full ranges,
#           brightness and contrast 0.3, saturation 0.5, a fifth of the images grey,
#           blur 1 in 5
#
# The development figures decide; the three real photos are looked at afterwards, as a
# check (every run predicts them, the last lines print the class and PCK@0.1 per photo).
#
#   configs/experiments/photos.sh                      # everything
#   VARIANTS="none strong" ABLATIONS=base configs/experiments/photos.sh
#
# Results and the decision: configs/README.md, "Training-time augmentation on the new
# generator". Needs target/release and python3; writes under $WORK. JOBS runs at a time.
set -euo pipefail
cd "$(dirname "$0")/../.."
B=${B:-target/release}
WORK=${WORK:-/tmp/photos}
JOBS=${JOBS:-2}
VARIANTS=${VARIANTS:-"none aug strong"}
ABLATIONS=${ABLATIONS:-"base bridge"}
REAL=crates/dataset/tests/data/ctu
mkdir -p "$WORK"

[ -d "$WORK/ctu" ] || $B/garm-data synth --out "$WORK/ctu" --count 3330 --seed 0 \
    --width 1280 --height 1024 --garments-per-class 4 --folded-share 0.3844
if ! [ -d "$WORK/bundle" ]; then
    $B/garm-data import --ctu "$WORK/ctu" --out "$WORK/bundle" --size 128
    $B/garm-data split "$WORK/bundle" --val 300 --seed 0 --stratify
fi
[ -d "$WORK/dev" ] || $B/garm-data dev "$WORK/bundle" --out "$WORK/dev" --count 300 --seed 0

python3 - "$WORK" $VARIANTS <<'PY'
import json, sys
work, names = sys.argv[1], sys.argv[2:]
for name in names:
    c = json.load(open("configs/quick.json"))
    if name == "none":
        del c["train_augment"]
    elif name == "aug":
        c["train_augment"].update(brightness=0.2, contrast=0.2, saturation=0.2,
                                  greyscale_probability=0.05, blur_probability=0.1)
    elif name != "strong":
        sys.exit(f"error: unknown variant {name}")
    json.dump(c, open(f"{work}/photos-{name}.json", "w"), indent=2)
PY

train() { # ABLATION VARIANT
    local out="$WORK/$1-$2"
    if ! [ -f "$out/model.bpk" ]; then
        rm -rf "$out"
        $B/garm --threads 1 train --data "$WORK/dev" --ablation "$1" \
            --config "$WORK/photos-$2.json" --out "$out" --seed 0 --quiet > "$out.log" 2>&1
    fi
    rm -rf "$out.real"
    mkdir -p "$out.real"
    $B/garm --threads 1 predict --run "$out" --ctu "$REAL" --decode per-class --quiet \
        --out "$out.real/predictions.json" --gt "$out.real/ground_truth.json" \
        --overlay "$out.real/overlays" > "$out.real/predict.log" 2>&1
}
export -f train; export B WORK REAL
for a in $ABLATIONS; do for v in $VARIANTS; do echo "$a $v"; done; done |
    xargs -P "$JOBS" -L1 bash -c 'train $0 $1'

for a in $ABLATIONS; do
    for v in $VARIANTS; do
        echo "$a $v: $(grep -E "epoch [0-9]+/[0-9]+:" "$WORK/$a-$v.log" | tail -1)"
        echo "  real photos: $($B/garm-eval --gt "$WORK/$a-$v.real/ground_truth.json" \
            --pred "$WORK/$a-$v.real/predictions.json" --pck-exclude fold_1,fold_2 \
            --json | python3 -c 'import json,sys; m=json.load(sys.stdin); print("class error", m["classification_error"], "PCK@0.1", m["pck"].get("0.1"))')"
        python3 - "$WORK/$a-$v.real/predictions.json" <<'PY'
import json, sys
for im in json.load(open(sys.argv[1]))["images"]:
    g = im.get("garment") or {}
    print(f"    {im['id']}: {g.get('class')} {g.get('score', 0):.2f}")
PY
    done
done
