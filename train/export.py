"""Exports a training checkpoint to the ONNX file the vision host loads: input `images`
[1, 3, H, W] (RGB, 0..1, letterboxed), outputs `yolo32` and `yolo16` (raw heads,
[1, 3 (5 + C), H/32, W/32] and [.., H/16, W/16]), IR version 8 / opset 13, and the metadata the
host reads: anchors (input pixels), masks, strides, scale_xy, input size and class names.

`--random-full-width` instead writes a standard full-width YOLOv4-tiny (416 × 416) with random
weights and the original anchors (tests use it: any YOLOv4-tiny export must load)."""

import argparse
import sys
from pathlib import Path

import onnx
import torch

sys.path.insert(0, str(Path(__file__).parent))
from model import YoloV4Tiny  # noqa: E402
from train import MASKS, SCALE_XY, STRIDES  # noqa: E402

ORIGINAL_ANCHORS = [[10, 14], [23, 27], [37, 58], [81, 82], [135, 169], [344, 319]]
ORIGINAL_MASKS = ((3, 4, 5), (1, 2, 3))


def export(model, in_w, in_h, anchors, masks, classes, out, extra=None):
    model.eval()
    x = torch.zeros(1, 3, in_h, in_w)
    out.parent.mkdir(parents=True, exist_ok=True)
    torch.onnx.export(
        model,
        x,
        str(out),
        opset_version=13,
        input_names=["images"],
        output_names=["yolo32", "yolo16"],
        dynamo=False,
    )
    m = onnx.load(str(out))
    m.ir_version = 8
    meta = {
        "anchors": ",".join(f"{v:.2f}" for wh in anchors for v in wh),
        "masks": ";".join(",".join(str(i) for i in g) for g in masks),
        "strides": ",".join(str(s) for s in STRIDES),
        "scale_xy": str(SCALE_XY),
        "input_size": f"{in_w}x{in_h}",
        "classes": ",".join(classes),
    }
    meta.update(extra or {})
    del m.metadata_props[:]
    for k, v in meta.items():
        p = m.metadata_props.add()
        p.key, p.value = k, v
    onnx.checker.check_model(m)
    onnx.save(m, str(out))
    print(f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB): " + ", ".join(f"{k}={v}" for k, v in meta.items()))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--checkpoint", type=Path, help="best.pt or last.pt from train.py")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--random-full-width", action="store_true")
    ap.add_argument("--classes", type=int, default=80, help="class count of the random model")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    if args.random_full_width:
        torch.manual_seed(args.seed)
        model = YoloV4Tiny(args.classes, 1.0)
        names = [f"class{i}" for i in range(args.classes)]
        export(model, 416, 416, ORIGINAL_ANCHORS, ORIGINAL_MASKS, names, args.out)
        return
    if args.checkpoint is None:
        raise SystemExit("--checkpoint is required (or --random-full-width)")
    state = torch.load(args.checkpoint, weights_only=False, map_location="cpu")
    model = YoloV4Tiny(1, state["width"])
    model.load_state_dict(state["model"])
    in_w, in_h = state["input"]
    extra = {
        "width": str(state["width"]),
        "epoch": str(state["epoch"]),
        "seed": str(state["seed"]),
    }
    export(model, in_w, in_h, state["anchors"], MASKS, ["pillow"], args.out, extra)


if __name__ == "__main__":
    main()
