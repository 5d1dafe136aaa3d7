#!/usr/bin/env python3
"""Issue 31's target, checked on a garm-eval prediction file (garm export --decode ...):
per validation image and landmark class, the points beyond what the predicted garment can
have of it (fold_1 and fold_2: 2, their two ends; any other class: 1), and the images
where a single-instance class has more than one point.

    garm export --run RUN --data BUNDLE --split val --gt gt.json --pred pred.json --decode per-class
    python3 configs/experiments/per-class-check.py pred.json
"""
import collections
import json
import sys

FOLDS = {"fold_1", "fold_2"}

pred = json.load(open(sys.argv[1]))
over_cap = 0
single_dup_images = 0
points = 0
for image in pred["images"]:
    counts = collections.Counter(l["class"] for l in image["landmarks"])
    points += sum(counts.values())
    over_cap += sum(max(0, n - (2 if c in FOLDS else 1)) for c, n in counts.items())
    if any(n > 1 for c, n in counts.items() if c not in FOLDS):
        single_dup_images += 1
n = len(pred["images"])
print(f"decoding={pred.get('decoding')} images={n} points_per_image={points / n:.2f} "
      f"points_over_cap={over_cap} images_with_a_single_instance_class_twice={single_dup_images}")
