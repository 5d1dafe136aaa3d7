"""Writes original_crosscheck.json: random ground truth and predictions scored by the
GarmNet authors' own evaluation functions, for `garm-eval`'s test `original_protocol_
matches_the_authors_code` to compare with.

Not a test dependency: the JSON is committed. To regenerate it you need numpy and a
checkout of the authors' repository (github danfergo/garment):

    python3 original_crosscheck.py PATH/TO/garment > original_crosscheck.json

The script loads the functions it needs from that checkout at run time (nothing of it
is copied here): `metrics.tensor_iou`, `metrics.mean_average_precision`,
`metrics.iou_accuracy`, `math.iou`, `math.intersection`, `math.coord_to_box` and
`ground_truth_io.LossLoader.as_input`. One change is made to `mean_average_precision`
so that it runs under Python 3 as it ran under Python 2: its precision/recall array is
filled with NaN instead of None (both compare false with a threshold; under Python 3
None raises). The geometry is the paper's: 224 px, 12 x 12 anchors, stride 18, box 26.
"""

import ast
import json
import random
import sys

import numpy as np

REPO = sys.argv[1]


def load(path, names, namespace):
    tree = ast.parse(open(f"{REPO}/{path}").read())
    nodes = [n for n in tree.body if getattr(n, "name", None) in names
             or (isinstance(n, ast.Assign) and any(getattr(t, "id", None) in names for t in n.targets))]
    code = ast.unparse(ast.Module(body=nodes, type_ignores=[]))
    code = code.replace("np.full([n_classes, n_proposals, 2], None)",
                        "np.full([n_classes, n_proposals, 2], np.nan)")
    exec(code, namespace)


ns = {"np": np, "random": random}
load("garmnet/lib/util/math.py", {"intersection", "iou", "coord_to_box"}, ns)
load("garmnet/lib/util/metrics.py",
     {"D", "epsilon", "iou_threshold", "tensor_iou", "mean_average_precision", "iou_accuracy"}, ns)
load("garmnet/model/ground_truth_io.py", {"LossLoader"}, ns)

rng = np.random.default_rng(20261220)
random.seed(0)
N, G, L = 8, 12, 28  # images, cells, landmark classes with background
loader = ns["LossLoader"](9, L, (26, 18, (G, G)))

gt_images, data_y, pred_images, preds_global = [], [], [], []
for n in range(N):
    k = int(rng.integers(3, 10))
    pts = rng.uniform(4, 220, size=(k, 2))
    classes = rng.integers(1, L, size=k)
    if n == 0:
        classes[1] = classes[0]  # one class twice in an image (a fold's two ends)
    ints = np.trunc(pts).astype(int)
    lms = [[int(x), int(y), int(c)] for (x, y), c in zip(ints, classes)]
    x1, y1 = pts.min(0)
    x2, y2 = pts.max(0)
    box_int = [int(x1), int(y1), int(x2) - int(x1), int(y2) - int(y1)]
    garment = int(rng.integers(0, 9))
    data_y.append([garment, box_int, lms])
    gt_images.append({
        "id": f"img{n}",
        "garment": {"class": garment, "box": [float(x1), float(y1), float(x2), float(y2)]},
        "landmarks": [{"class": int(c), "x": float(x), "y": float(y)} for (x, y), c in zip(pts, classes)],
    })
    # The prediction: right class for most images, a box near the ground truth's.
    pc = garment if n % 4 else (garment + 1) % 9
    jitter = rng.normal(0, 8, size=4)
    pbox = np.array([x1, y1, x2 - x1, y2 - y1]) + jitter
    preds_global.append([pc, pbox])
    pred_images.append({"id": f"img{n}", "garment": {"class": int(pc),
                        "box": [float(pbox[0]), float(pbox[1]), float(pbox[0] + pbox[2]), float(pbox[1] + pbox[3])],
                        "score": 0.9}})

data_x = np.zeros((N, 224, 224, 3))
t_cls, t_reg, _, _ = loader.as_input((data_x, np.array(data_y, dtype=object)))
t_cls, t_reg = t_cls[:, :, :, :-1], t_reg[:, :, :, :-1]

# Predictions near the truth: the true class gets a boost at most positive anchors, the
# offsets are the true ones plus noise; everything else random.
logits = rng.normal(0, 1, size=(N, G, G, L))
truth = np.argmax(t_cls, axis=3)
boost = rng.uniform(0, 4, size=(N, G, G))
for n in range(N):
    for i in range(G):
        for j in range(G):
            c = truth[n, i, j]
            if rng.uniform() < 0.8:
                logits[n, i, j, c] += boost[n, i, j] + (2 if c else 0)
            else:
                logits[n, i, j, int(rng.integers(0, L))] += 3
probs = np.exp(logits) / np.exp(logits).sum(axis=3, keepdims=True)
p_reg = t_reg + rng.normal(0, 4, size=t_reg.shape)

aps = ns["mean_average_precision"]((t_cls, t_reg, None, None), (probs, p_reg, None, None))
acc = ns["iou_accuracy"](preds_global, data_y)

anchors = []
for n in range(N):
    cells = []
    for i in range(G):
        for j in range(G):
            c = int(np.argmax(probs[n, i, j]))
            cells.append([c, float(probs[n, i, j, c]), float(p_reg[n, i, j, 0]), float(p_reg[n, i, j, 1])])
    anchors.append({"id": f"img{n}", "anchors": cells})

json.dump({
    "gt": gt_images,
    "pred": pred_images,
    "anchors": {"grid": {"cells": G, "stride_px": 18.0, "box_px": 26.0}, "images": anchors},
    "expected": {"cls_loc_error": 1.0 - float(acc), "map": float(np.mean(aps[1:])),
                 "ap": [float(a) for a in aps[1:]]},
}, sys.stdout)
