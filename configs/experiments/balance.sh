#!/usr/bin/env bash
# GarmNet-B (A.D.)'s class balancing, and what a cheaper one buys (issue 26): `ad` trained
# on the development bundle of model-size.sh (2730 training images, 300 development
# images; the 300 validation images Table 1 scores are not in it), augmented as
# configs/quick.pipeline.json augments (Gaussian noise 10, HSV hue rotation 10 degrees)
# under two balancings: `auto` (the original code's factors, 8234 copies) and `sqrt`
# (4321 copies). Then, since `sqrt` makes a seed of the reproduction
# train 24 % fewer images an epoch, GarmNet and `ad` on `sqrt` at the epochs
# that saving pays for (EPOCHS, default 28).
#
#   configs/experiments/model-size.sh    # first: the data (its step 1)
#   configs/experiments/balance.sh       # ~60 min of both cores here
#
# Results and the decision: configs/README.md, "A.D.'s balancing pays for six epochs".
# Needs target/release and python3; writes under $WORK. Two runs at a time, one thread
# each.
set -euo pipefail
cd "$(dirname "$0")/../.."
B=${B:-target/release}
WORK=${WORK:-/tmp/model-size}
EPOCHS=${EPOCHS:-28}
CONFIG=${CONFIG:-configs/quick.json}
DATA="$WORK/dev128"
[ -d "$DATA" ] || { echo "error: no development bundle: run model-size.sh first: $DATA" >&2; exit 1; }

for bal in auto sqrt; do
    [ -d "$DATA-bal-$bal" ] || $B/garm-data augment "$DATA" --out "$DATA-bal-$bal" \
        --balance $bal --noise-sigma 10 --hue-mode hsv --hue-sigma 10 --seed 0
done
python3 - "$CONFIG" "$EPOCHS" "$WORK/balance-e$EPOCHS.json" <<'PY'
import json, sys
c = json.load(open(sys.argv[1]))
c["epochs"] = int(sys.argv[2])
json.dump(c, open(sys.argv[3], "w"), indent=2)
PY

train() { # DATA ABLATION CONFIG OUT
    [ -f "$WORK/$4/model.bpk" ] && return 0
    rm -rf "${WORK:?}/$4"
    $B/garm --threads 1 train --data "$1" --ablation "$2" --config "$3" \
        --out "$WORK/$4" --seed 0 --quiet > "$WORK/$4.log" 2>&1
}
export -f train; export B WORK
{
    echo "$DATA-bal-auto ad $CONFIG ad-bal-auto"
    echo "$DATA-bal-sqrt ad $CONFIG ad-bal-sqrt"
    echo "$DATA-bal-sqrt ad $WORK/balance-e$EPOCHS.json ad-sqrt-e$EPOCHS"
    echo "$DATA base $WORK/balance-e$EPOCHS.json base-e$EPOCHS"
} | xargs -P 2 -L 1 bash -c 'train "$@"' _

for run in ad-bal-auto ad-bal-sqrt ad-sqrt-e$EPOCHS base-e$EPOCHS; do
    echo "$run: $(grep -E "epoch [0-9]+/[0-9]+:" "$WORK/$run.log" | tail -1)"
    echo "  $(grep -E " in [0-9.]+ s " "$WORK/$run.log" | tail -1)"
done
