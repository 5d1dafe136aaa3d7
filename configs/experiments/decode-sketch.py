"""Per-class decoding sketched on a prediction file (configs/README.md, "Epochs, the score
threshold and the decoding"): per image and landmark class keep the best-scoring point (two
for the fold classes), or with `nms D` every point at least D px (paper frame) from a better
one of its class. Then score the result with garm-eval.

    python3 configs/experiments/decode-sketch.py PRED.json OUT.json topk 0
    python3 configs/experiments/decode-sketch.py PRED.json OUT.json nms 13
    target/release/garm-eval --gt GT.json --pred OUT.json
"""
import json
import math
import sys

pred = json.load(open(sys.argv[1]))
out, mode, min_dist_px = sys.argv[2], sys.argv[3], float(sys.argv[4])
for image in pred["images"]:
    by_class = {}
    for point in image["landmarks"]:
        by_class.setdefault(point["class"], []).append(point)
    kept = []
    for name, points in by_class.items():
        points.sort(key=lambda p: -p["score"])
        limit = 10**9 if mode == "nms" else (2 if name.startswith("fold") else 1)
        chosen = []
        for p in points:
            if len(chosen) >= limit:
                break
            if all(math.hypot(p["x"] - q["x"], p["y"] - q["y"]) >= min_dist_px for q in chosen):
                chosen.append(p)
        kept += chosen
    image["landmarks"] = kept
json.dump(pred, open(out, "w"))
