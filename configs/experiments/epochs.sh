#!/usr/bin/env bash
# The quick profile's epochs once more, now that one seed of the reproduction trains in
# about 17 of its 30 minutes (issue 26): GarmNet and GarmNet-B (`base`, `bridge`, seed 0,
# one thread each, side by side) at E epochs on the development bundle of model-size.sh
# (2730 training images, 300 development images; the 300 validation images Table 1 scores
# are not in it), then each run's development predictions re-decoded at lower landmark
# score thresholds, since the VOC mAP ranks the landmarks and a threshold only cuts the
# ranking short.
#
#   configs/experiments/model-size.sh          # first: the data (its step 1)
#   EPOCHS=30 configs/experiments/epochs.sh
#
# Results and the decision: configs/README.md, "Epochs and the score threshold". Needs
# target/release and python3; writes under $WORK.
set -euo pipefail
cd "$(dirname "$0")/../.."
B=${B:-target/release}
WORK=${WORK:-/tmp/model-size}
EPOCHS=${EPOCHS:-30}
DATA="$WORK/dev128"
[ -d "$DATA" ] || { echo "error: no development bundle: run model-size.sh first: $DATA" >&2; exit 1; }

python3 - "$EPOCHS" "$WORK/e$EPOCHS.json" <<'PY'
import json, sys
c = json.load(open("configs/quick.json"))
c["epochs"] = int(sys.argv[1])
json.dump(c, open(sys.argv[2], "w"), indent=2)
PY
train() { # ABLATION
    local out="$WORK/$1-e$EPOCHS"
    [ -f "$out/model.bpk" ] && return 0
    rm -rf "$out"
    $B/garm --threads 1 train --data "$DATA" --ablation "$1" --config "$WORK/e$EPOCHS.json" \
        --out "$out" --seed 0 --quiet > "$out.log" 2>&1
}
export -f train; export B WORK EPOCHS DATA
printf '%s\n' base bridge | xargs -P 2 -I{} bash -c 'train {}'

# The same weights decoded at other thresholds: a copy of the run whose config differs in
# `score_threshold` only (decoding reads it; training never does).
for ablation in base bridge; do
    run="$WORK/$ablation-e$EPOCHS"
    for t in 0.2 0.1 0.05 0.02; do
        copy="$WORK/t/$ablation-e$EPOCHS-t$t"
        rm -rf "$copy"; mkdir -p "$copy"
        cp "$run/model.bpk" "$copy/"
        python3 - "$run/config.json" "$copy/config.json" "$t" <<'PY'
import json, sys
c = json.load(open(sys.argv[1]))
c["score_threshold"] = float(sys.argv[3])
json.dump(c, open(sys.argv[2], "w"), indent=2)
PY
        $B/garm --threads 2 export --run "$copy" --data "$DATA" --gt "$copy-gt.json" \
            --pred "$copy-pred.json" --force > /dev/null
        $B/garm-eval --json --gt "$copy-gt.json" --pred "$copy-pred.json" | python3 -c "
import json, sys
m = json.load(sys.stdin)
print(f'$ablation e$EPOCHS threshold $t: classif {100*m[\"classification_error\"]:.1f} %, '
      f'cls+loc {100*m[\"cls_loc_error\"]:.1f} %, mAP 11-pt {100*m[\"map_11pt\"]:.1f} %, '
      f'duplicates/image {m[\"duplicates_per_image\"]:.2f}')"
    done
done
