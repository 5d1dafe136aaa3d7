#!/usr/bin/env bash
# Two builds train the same CTU weights (issue 28: the taxonomy a bundle carries must not
# change the CTU path): each build makes its own synthetic CTU tree, bundle and split with
# the tiny profile's data settings, trains GarmNet (`base`, seed 0, one thread) for one
# epoch of configs/tiny.json, and the tensors of the two model.bpk files are compared byte
# for byte. (The files themselves differ even between two runs of one build: burn's record
# names each parameter with a random `param_id` in the metadata before the tensor data.)
#
#   OLD=/tmp/old-bin NEW=target/release configs/experiments/same-weights.sh
#
# OLD and NEW are folders holding `garm-data` and `garm` (copy them out of target/release
# before rebuilding). Exits 0 when the weights are identical; writes under $WORK.
set -euo pipefail
cd "$(dirname "$0")/../.."
WORK=${WORK:-/tmp/same-weights}
: "${OLD:?set OLD to the folder of the old build}" "${NEW:=target/release}"
rm -rf "$WORK" && mkdir -p "$WORK"
python3 - "$WORK/one-epoch.json" <<'PY'
import json, sys
c = json.load(open("configs/tiny.json"))
c["epochs"] = 1
json.dump(c, open(sys.argv[1], "w"), indent=2)
PY
for side in old new; do
    B=$([ $side = old ] && echo "$OLD" || echo "$NEW")
    d="$WORK/$side"
    "$B/garm-data" synth --out "$d/ctu" --count 24 --seed 0 --width 160 --height 128 \
        --garments-per-class 2 --folded-share 0.3844 > /dev/null
    "$B/garm-data" import --ctu "$d/ctu" --out "$d/bundle" --size 64 > /dev/null
    "$B/garm-data" split "$d/bundle" --val 9 --seed 0 > /dev/null
    "$B/garm" --threads 1 train --data "$d/bundle" --ablation base --config "$WORK/one-epoch.json" \
        --out "$d/run" --seed 0 --quiet > "$d/train.log" 2>&1
done
# A .bpk file: "NRUB", a 2-byte version, the metadata's length (u32 little endian), the
# metadata (names, shapes, offsets, param ids), then the tensor data.
python3 - "$WORK/old/run/model.bpk" "$WORK/new/run/model.bpk" <<'PY'
import struct, sys
def tensors(path):
    b = open(path, "rb").read()
    assert b[:4] == b"NRUB", f"{path} is not a burn record"
    n = struct.unpack("<I", b[6:10])[0]
    return b[10 + n:]
old, new = (tensors(p) for p in sys.argv[1:])
if old != new:
    sys.exit("error: the weights differ")
print(f"identical weights ({len(new)} bytes of tensor data)")
PY
