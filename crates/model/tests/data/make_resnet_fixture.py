"""Writes the tiny torchvision ResNet state-dict fixture for garm-model's weight-loading test.

Generated with torch 2.15.0+cu132 and torchvision 0.29.2+cu132 (run on the CPU), safetensors 0.8.0.

Regenerate (from the repository root, with a Python environment that has torch, torchvision and
safetensors; the files are rewritten only with --force):

    python crates/model/tests/data/make_resnet_fixture.py --force

The model is torchvision's own `ResNet` class with `BasicBlock` and one block per stage, built by
torchvision's own `_make_layer`, so the state-dict keys and the downsample structure are exactly
torchvision's. Only the widths differ: 4, 8, 16, 32 instead of 64, 128, 256, 512 (torchvision
hardcodes the latter, so the stem, the four stages and `fc` are rebuilt after `ResNet.__init__`).
Batch-norm weight, bias, running_mean and running_var are set to random values far from the
defaults (1, 0, 0, 1) so that a loader that skips them is caught; `num_batches_tracked` is kept
(an int64 scalar) as in real state dicts.

Outputs, next to this script:
  tiny_resnet.pth            torch.save(state_dict) (zip format)
  tiny_resnet.safetensors    the same tensors as safetensors
  tiny_resnet_expected.json  versions, every key with shape and dtype, full values for a handful
                             of keys, and a reference forward pass (eval mode) on a fixed input
"""

import argparse
import json
from pathlib import Path

import torch
import torch.nn as nn
import torchvision
from torchvision.models.resnet import BasicBlock, ResNet

WIDTHS = (4, 8, 16, 32)
NUM_CLASSES = 9
SEED = 0
EXPECTED_KEYS = [
    "conv1.weight",
    "bn1.weight",
    "bn1.bias",
    "bn1.running_mean",
    "bn1.running_var",
    "layer2.0.conv1.weight",
    "layer2.0.downsample.0.weight",
    "layer2.0.downsample.1.running_var",
    "layer4.0.bn2.weight",
]
# Forward input: 1x3x32x32, x[0, c, h, w] = ((c * 1024 + h * 32 + w) % 17) / 8 - 1 (exact in f32).
INPUT_SHAPE = (1, 3, 32, 32)
INPUT_FORMULA = "x[0, c, h, w] = ((c * 1024 + h * 32 + w) % 17) / 8 - 1"


class TinyResNet(ResNet):
    """torchvision's ResNet-BasicBlock with one block per stage and widths 4/8/16/32."""

    def __init__(self) -> None:
        super().__init__(BasicBlock, [1, 1, 1, 1], num_classes=NUM_CLASSES)
        w1, w2, w3, w4 = WIDTHS
        self.inplanes = w1
        self.conv1 = nn.Conv2d(3, w1, kernel_size=7, stride=2, padding=3, bias=False)
        self.bn1 = self._norm_layer(w1)
        self.layer1 = self._make_layer(BasicBlock, w1, 1)
        self.layer2 = self._make_layer(BasicBlock, w2, 1, stride=2)
        self.layer3 = self._make_layer(BasicBlock, w3, 1, stride=2)
        self.layer4 = self._make_layer(BasicBlock, w4, 1, stride=2)
        self.fc = nn.Linear(w4 * BasicBlock.expansion, NUM_CLASSES)
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")


def randomise_batch_norms(model: nn.Module) -> None:
    """Non-default BN statistics and affine parameters, drawn from the global (seeded) generator."""
    with torch.no_grad():
        for m in model.modules():
            if isinstance(m, nn.BatchNorm2d):
                n = m.num_features
                m.weight.copy_(torch.rand(n) + 0.5)  # U(0.5, 1.5)
                m.bias.copy_(torch.randn(n) * 0.1)
                m.running_mean.copy_(torch.randn(n) * 0.1)
                m.running_var.copy_(torch.rand(n) * 1.5 + 0.5)  # U(0.5, 2.0)
                m.num_batches_tracked.fill_(7)


def check_torchvision_names(state: dict) -> None:
    """Every key must be a resnet18 key, and these must be all of resnet18's block-0 keys."""
    ref = torchvision.models.resnet18(weights=None).state_dict().keys()
    ref_block0 = {k for k in ref if not k.startswith("layer") or k.split(".")[1] == "0"}
    assert set(state) == ref_block0, sorted(set(state) ^ ref_block0)


def fixed_input() -> torch.Tensor:
    _, c, h, w = INPUT_SHAPE
    idx = torch.arange(c * h * w, dtype=torch.int64).reshape(INPUT_SHAPE)
    return ((idx % 17).to(torch.float32) / 8.0) - 1.0


def entry(t: torch.Tensor) -> dict:
    return {"shape": list(t.shape), "values": t.detach().to(torch.float32).flatten().tolist()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out-dir", type=Path, default=Path(__file__).resolve().parent)
    ap.add_argument("--force", action="store_true", help="overwrite existing outputs")
    a = ap.parse_args()
    pth = a.out_dir / "tiny_resnet.pth"
    st = a.out_dir / "tiny_resnet.safetensors"
    js = a.out_dir / "tiny_resnet_expected.json"
    existing = [p for p in (pth, st, js) if p.exists()]
    if existing and not a.force:
        raise SystemExit(f"refusing to overwrite {', '.join(map(str, existing))} (pass --force)")

    torch.manual_seed(SEED)
    model = TinyResNet()
    randomise_batch_norms(model)
    model.eval()
    state = {k: v.contiguous().clone() for k, v in model.state_dict().items()}
    check_torchvision_names(state)

    with torch.no_grad():
        x = fixed_input()
        h = model.maxpool(model.relu(model.bn1(model.conv1(x))))
        c3 = model.layer3(model.layer2(model.layer1(h)))
        c4 = model.layer4(c3)
        logits = model.fc(torch.flatten(model.avgpool(c4), 1))
        assert torch.equal(logits, model(x))

    torch.save(state, pth)
    try:
        from safetensors.torch import save_file
    except ImportError:
        print("safetensors not installed: skipping", st)
    else:
        save_file(state, str(st))

    doc = {
        "generator": "crates/model/tests/data/make_resnet_fixture.py",
        "regenerate": "python crates/model/tests/data/make_resnet_fixture.py --force",
        "torch": torch.__version__,
        "torchvision": torchvision.__version__,
        "seed": SEED,
        "widths": list(WIDTHS),
        "num_classes": NUM_CLASSES,
        "keys": [
            {"name": k, "shape": list(v.shape), "dtype": str(v.dtype).removeprefix("torch.")}
            for k, v in state.items()
        ],
        "tensors": {k: entry(state[k]) for k in EXPECTED_KEYS},
        "forward": {
            "mode": "eval (batch norm uses running statistics)",
            "input_shape": list(INPUT_SHAPE),
            "input_formula": INPUT_FORMULA,
            "layer3": entry(c3),
            "layer4": entry(c4),
            "logits": entry(logits),
        },
    }
    js.write_text(json.dumps(doc, indent=1) + "\n")
    for p in (pth, st, js):
        if p.exists():
            print(f"{p.stat().st_size:>8} {p}")


if __name__ == "__main__":
    main()
