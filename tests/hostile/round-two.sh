#!/usr/bin/env bash
# Issue 29's hostile pass, repeatable: the eight root causes (and the two side notes)
# tried as a user would, on tiny data, each with the outcome it must have. Prints one
# line per case and the totals; exits 1 if any case has another outcome.
#
#   cargo build --release && tests/hostile/round-two.sh      # MESSAGES=0: no messages
#
# Every case is also an automated test (named in the comment before it); this script is
# the user's view: the binaries, their exit codes and their messages.
set -uo pipefail
cd "$(dirname "$0")/../.."
B=${B:-$PWD/target/release}
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
PASS=0
FAIL=0
LOG="$T/last.log"

say() { printf '%-4s %s\n' "$1" "$2"; }
result() { # OK NAME DETAIL
    if [ "$1" = 0 ]; then PASS=$((PASS + 1)); say ok "$2"; else FAIL=$((FAIL + 1)); say FAIL "$2: $3"; fi
}
# refused NAME SUBSTRING CMD...: exit 1, the message holds SUBSTRING, no panic.
refused() {
    local name=$1 want=$2; shift 2
    "$@" > "$LOG" 2>&1; local rc=$?
    local ok=1
    [ "$rc" = 1 ] && grep -qF -- "$want" "$LOG" && ! grep -q panicked "$LOG" && ok=0
    result $ok "$name" "exit $rc, wanted \"$want\": $(tail -c 400 "$LOG")"
    [ "${MESSAGES:-1}" = 1 ] && echo "       $(grep -m1 '^error' "$LOG" | cut -c1-220)"
}
# succeeds NAME CMD...: exit 0.
succeeds() {
    local name=$1; shift
    "$@" > "$LOG" 2>&1; local rc=$?
    result $([ "$rc" = 0 ] && echo 0 || echo 1) "$name" "exit $rc: $(tail -c 400 "$LOG")"
}
# holds NAME TEST...: a condition on what is left afterwards.
holds() {
    local name=$1; shift
    if "$@"; then result 0 "$name" ""; else result 1 "$name" "condition failed: $*"; fi
}

D="$B/garm-data"
G="$B/garm --threads 1"
E="$B/garm-eval"
CFG=configs/tiny.json

# The data: a synthetic CTU tree, its import, a split.
$D synth --out "$T/ctu" --count 24 --seed 0 --width 160 --height 128 --garments-per-class 2 > /dev/null
$D import --ctu "$T/ctu" --out "$T/b" --size 64 > /dev/null
$D split "$T/b" --val 9 --seed 0 > /dev/null
$G train --data "$T/b" --ablation base --config $CFG --out "$T/run" --quiet > /dev/null
IMG=$(ls "$T"/b/images/*.png | head -1)

echo "== 1. --force replaces only what the command writes (bundle::identify; dataset tests)"
mkdir -p "$T/f1/thesis" && echo '{"not": "a bundle"}' > "$T/f1/bundle.json" && echo draft > "$T/f1/thesis/ch1.tex"
refused "import --force onto a garbage bundle.json beside a thesis/" "refusing to replace" \
    $D import --ctu "$T/ctu" --out "$T/f1" --size 64 --force
holds "  and the thesis is still there" test -f "$T/f1/thesis/ch1.tex"
refused "synth --force onto an imported bundle" "refusing to replace" \
    $D synth --out "$T/b" --count 4 --seed 0 --width 160 --height 128 --force
refused "import --force onto a CTU tree" "refusing to replace" \
    $D import --ctu "$T/b" --out "$T/ctu" --size 64 --force
$D import --ctu "$T/ctu" --out "$T/b2" --size 64 > /dev/null
succeeds "import --force onto its own earlier import" \
    $D import --ctu "$T/ctu" --out "$T/b2" --size 64 --force
refused "augment --force onto a plain import" "refusing to replace" \
    $D augment "$T/b" --out "$T/b2" --seed 0 --force
ln -s "$T/b2" "$T/link"
refused "import --force onto a symlink" "symlink" \
    $D import --ctu "$T/ctu" --out "$T/link" --size 64 --force

echo "== 2. xtask reproduce keeps a user's files (xtask replace_run_folder; tests/reproduce.rs)"
mkdir -p "$T/f2/base-s0" && echo mine > "$T/f2/base-s0/notes.txt"
if [ "${WITH_XTASK:-0}" = 1 ]; then
    refused "reproduce onto a run folder holding notes.txt" "notes.txt" \
        cargo xtask reproduce --profile tiny --out "$T/f2"
    holds "  and notes.txt is still there" test -f "$T/f2/base-s0/notes.txt"
else
    say skip "reproduce onto a run folder holding notes.txt (WITH_XTASK=1 runs it)"
fi

echo "== 3. concurrent writers (garm_io::OutputLock; io and model tests)"
( $D import --ctu "$T/ctu" --out "$T/c3" --size 64 > "$T/c3a.log" 2>&1; echo $? > "$T/c3a.rc" ) &
( $D import --ctu "$T/ctu" --out "$T/c3" --size 64 > "$T/c3b.log" 2>&1; echo $? > "$T/c3b.rc" ) &
wait
rcs="$(cat "$T/c3a.rc") $(cat "$T/c3b.rc")"
holds "two imports to one folder: one succeeds, one is refused ($rcs)" \
    test "$(echo "$rcs" | tr ' ' '\n' | sort | tr '\n' ' ')" = "0 1 "
holds "  the loser names the holder or the finished output" \
    grep -qE "is writing this output|refusing to overwrite" "$T/c3a.log" "$T/c3b.log"
succeeds "  and the winner's bundle is whole" $D stats "$T/c3"
( $G train --data "$T/b" --ablation base --config $CFG --out "$T/r3" --quiet > "$T/r3a.log" 2>&1; echo $? > "$T/r3a.rc" ) &
( $G train --data "$T/b" --ablation base --config $CFG --out "$T/r3" --quiet > "$T/r3b.log" 2>&1; echo $? > "$T/r3b.rc" ) &
wait
rcs="$(cat "$T/r3a.rc") $(cat "$T/r3b.rc")"
holds "two trains to one run folder: one succeeds, one is refused ($rcs)" \
    test "$(echo "$rcs" | tr ' ' '\n' | sort | tr '\n' ' ')" = "0 1 "
holds "  and the winner's config.json, run.mcap and model.bpk remain" \
    test -f "$T/r3/config.json" -a -f "$T/r3/run.mcap" -a -f "$T/r3/model.bpk"
echo 999999 > "$T/c4.lock"   # a lock of a process that does not exist
touch "$T/c4.tmp-999999"     # the leftover of a killed writer
succeeds "a stale lock and a dead writer's leftover are taken over" \
    $D import --ctu "$T/ctu" --out "$T/c4" --size 64
holds "  and the leftover is gone" test ! -e "$T/c4.tmp-999999"

echo "== 4. resume checks what it resumes (train/preflight.rs, checkpoint.rs; model tests)"
python3 - "$CFG" "$T/long.json" <<'PY'
import json, sys
c = json.load(open(sys.argv[1])); c["epochs"] = 3; json.dump(c, open(sys.argv[2], "w"))
PY
fresh_partial() { # OUT: a run stopped after its first epoch's checkpoint
    rm -rf "$1"; cp -r "$T/partial" "$1"
}
# A partial run: train 3 epochs, keep the checkpoint of epoch 1 by copying mid-way is
# timing-dependent, so make one from a finished run by rolling its state back instead.
$G train --data "$T/b" --ablation base --config "$T/long.json" --out "$T/partial" --quiet > /dev/null
rm -f "$T/partial/model.bpk"
python3 - "$T/partial/checkpoint/state.json" <<'PY'
import json, sys
p = sys.argv[1]; s = json.load(open(p)); print(s.get("epochs_done"))
PY
fresh_partial "$T/p1"
python3 - "$T/p1/checkpoint/state.json" <<'PY'
import json, sys
p = sys.argv[1]; s = json.load(open(p)); s["epochs_done"] = 99; json.dump(s, open(p, "w"))
PY
refused "resume with epochs_done past the config's epochs" "more than the config's 3" \
    $G train --data "$T/b" --ablation base --config "$T/long.json" --out "$T/p1" --resume --quiet
fresh_partial "$T/p2"; rm "$T/p2/checkpoint/state.json"
refused "resume with checkpoint weights but no state.json" "state.json" \
    $G train --data "$T/b" --ablation base --config "$T/long.json" --out "$T/p2" --resume --quiet
fresh_partial "$T/p3"
f=$(ls "$T"/p3/checkpoint/optim* 2>/dev/null | head -1)
if [ -n "$f" ]; then
    python3 -c "import sys; p=sys.argv[1]; b=bytearray(open(p,'rb').read()); b[len(b)//2]^=0xFF; open(p,'wb').write(b)" "$f"
    refused "resume with a flipped byte in the optimizer state" "$(basename "$f")" \
        $G train --data "$T/b" --ablation base --config "$T/long.json" --out "$T/p3" --resume --quiet
fi
fresh_partial "$T/p4"
$D split "$T/b" --val 9 --seed 7 --force > /dev/null
refused "resume on a bundle re-split under the same path" "the bundle's tables are not those the run trained on" \
    $G train --data "$T/b" --ablation base --config "$T/long.json" --out "$T/p4" --resume --quiet
$D split "$T/b" --val 9 --seed 0 --force > /dev/null

echo "== 5. configs that cannot run (train/memory.rs; model tests)"
python3 - "$CFG" "$T" <<'PY'
import json, sys
c = json.load(open(sys.argv[1]))
w = json.loads(json.dumps(c)); w["model"]["trunk"]["base_width"] = 1024
json.dump(w, open(sys.argv[2] + "/wide.json", "w"))
b = json.loads(json.dumps(c)); b["model"]["image_size"] = 2048; b["batch_size"] = 4096
json.dump(b, open(sys.argv[2] + "/batch.json", "w"))
PY
refused "base_width 1024" "this machine has available" \
    $G train --data "$T/b" --ablation base --config "$T/wide.json" --out "$T/w5" --quiet
holds "  and no run folder is left" test ! -e "$T/w5"
refused "batch 4096 of 2048-px images" "for a batch of 4096" \
    $G train --data "$T/b" --ablation base --config "$T/batch.json" --out "$T/w6" --quiet
mkdir -p "$T/huge" && cp "$T/run/model.bpk" "$T/huge/"
python3 - "$T/run/config.json" "$T/huge/config.json" <<'PY'
import json, sys
c = json.load(open(sys.argv[1]))
c["model"]["trunk"].update(base_width=1024, block="bottleneck", blocks=[64, 64, 64, 64])
json.dump(c, open(sys.argv[2], "w"))
PY
refused "predict with a hand-made run too large to load" "refusing to load the run" \
    $G predict --run "$T/huge" "$IMG"

echo "== 6. damaged robot logs (runlog robot/read.rs; runlog and model tests)"
succeeds "predict --mcap over a run log" $G predict --run "$T/run" --mcap "$T/run/run.mcap" --out "$T/m0.mcap" --quiet
python3 - "$T/run/run.mcap" "$T" <<'PY'
import struct, sys
b = open(sys.argv[1], "rb").read(); out = sys.argv[2]
pos, chunks = 8, []
while pos + 9 <= len(b):
    op = b[pos]; n = struct.unpack_from("<Q", b, pos + 1)[0]
    if op == 0x06: chunks.append((pos, n))
    pos += 9 + n
p, n = chunks[len(chunks) // 2]
d = bytearray(b); d[p + 9 + n - 2] ^= 0xFF; open(out + "/crc.mcap", "wb").write(d)
d = bytearray(b); struct.pack_into("<Q", d, p + 9 + 16, 1 << 40); open(out + "/tib.mcap", "wb").write(d)
p0, n0 = chunks[0]
open(out + "/cut.mcap", "wb").write(b[: p0 + 9 + n0 // 2])
PY
refused "a flipped byte in a chunk" "the input is damaged" \
    $G predict --run "$T/run" --mcap "$T/crc.mcap" --out "$T/m1.mcap" --quiet
holds "  and no annotated copy is written" test ! -e "$T/m1.mcap"
refused "a chunk declaring 1 TiB" "a chunk declares 1099511627776 bytes" \
    $G predict --run "$T/run" --mcap "$T/tib.mcap" --out "$T/m2.mcap" --quiet
refused "a log cut inside its first chunk" "a recording cut short" \
    $G predict --run "$T/run" --mcap "$T/cut.mcap" --out "$T/m3.mcap" --quiet

echo "== 7. weights of another architecture (checkpoint::load_model; model tests)"
mkdir -p "$T/other" && cp "$T/run/config.json" "$T/other/"
python3 - "$CFG" "$T/w8.json" <<'PY'
import json, sys
c = json.load(open(sys.argv[1])); c["model"]["trunk"]["base_width"] = 8; c["epochs"] = 1
json.dump(c, open(sys.argv[2], "w"))
PY
$G train --data "$T/b" --ablation base --config "$T/w8.json" --out "$T/r8" --quiet > /dev/null
cp "$T/r8/model.bpk" "$T/other/"
refused "predict with weights of a wider network" "another architecture" \
    $G predict --run "$T/other" "$IMG"

echo "== 8. readers that trust values (eval format.rs, io read.rs, dataset import.rs)"
$G export --run "$T/run" --data "$T/b" --gt "$T/gt.json" --pred "$T/pred.json" > /dev/null 2>&1
succeeds "garm-eval on garm export's files" $E --gt "$T/gt.json" --pred "$T/pred.json"
refused "garm-eval on an endless input" "refusing to read more than" $E --gt /dev/zero --pred "$T/pred.json"
$G predict --run "$T/run" "$IMG" --out "$T/photo.json" > /dev/null 2>&1
python3 - "$T/photo.json" "$T/gt.json" "$T/p-frame.json" <<'PY'
import json, sys
p = json.load(open(sys.argv[1])); g = json.load(open(sys.argv[2]))
p["images"][0]["id"] = g["images"][0]["id"]; p["images"][0]["width_px"] = 1280
json.dump(p, open(sys.argv[3], "w"))
PY
refused "predictions in another frame than the ground truth" "but the ground truth is in 224 x 224 px" \
    $E --gt "$T/gt.json" --pred "$T/p-frame.json"
python3 - "$T/pred.json" "$T/p-score.json" <<'PY'
import json, sys
p = json.load(open(sys.argv[1]))
for im in p["images"]:
    if im.get("garment"): im["garment"]["score"] = 2.0; break
json.dump(p, open(sys.argv[2], "w"))
PY
refused "a score of 2" "outside the plausible range [0, 1]" $E --gt "$T/gt.json" --pred "$T/p-score.json"
refused "a config that is /dev/zero" "larger than 64.0 MiB" \
    $G train --data "$T/b" --ablation base --config /dev/zero --out "$T/z" --quiet
cp -r "$T/ctu" "$T/ctu-w"
python3 - "$T/ctu-w/wardrobe.json" <<'PY'
import json, sys
p = sys.argv[1]; w = json.load(open(p)); k = next(iter(w["photos"])); w["photos"][k] += 1
json.dump(w, open(p, "w"))
PY
refused "wardrobe photo counts that disagree with its samples" "photos in \`photos\`" \
    $D import --ctu "$T/ctu-w" --out "$T/bw" --size 64
cp -r "$T/b" "$T/b-size"
python3 - "$T/b-size/bundle.json" <<'PY'
import json, sys
p = sys.argv[1]; m = json.load(open(p)); m["image_size_px"] = 128; json.dump(m, open(p, "w"))
PY
refused "bundle.json's image size contradicting its images" "bundle.json says 128 x 128" \
    $G train --data "$T/b-size" --ablation base --config $CFG --out "$T/rs" --quiet
cp -r "$T/ctu" "$T/ctu-p"
y=$(ls "$T"/ctu-p/*/*.yaml | head -1)
sed -i 's|^path_c: .*|path_c: ../../../../etc/passwd|' "$y"
refused "a CTU path_c outside its folder" "invalid path_c" $D import --ctu "$T/ctu-p" --out "$T/bp" --size 64

echo
echo "$PASS cases as expected, $FAIL not"
[ "$FAIL" = 0 ]
