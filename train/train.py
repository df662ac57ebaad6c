"""Trains the pillow detector (YOLOv4-tiny topology, width multiplier) from scratch on the R2O
images that `vision-host yolo-dataset` writes (`images/*.png`, `labels/*.txt` in Darknet format).

Seeded (`--seed`), time-boxed (`--minutes`: the cosine learning-rate schedule runs on the time
spent, so it completes within the budget even on a busy machine), checkpointed every
epoch (`last.pt`, `best.pt` by validation F1 × IoU) and resumable (`--resume`). Images are
letterboxed exactly as the vision host does at inference (bilinear at pixel centres, grey 0.5
padding), so training sees what inference sees.
"""

import argparse
import json
import math
import os
import random
import sys
import time
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from PIL import Image

sys.path.insert(0, str(Path(__file__).parent))
from model import YoloV4Tiny  # noqa: E402

SCALE_XY = 1.05
STRIDES = (32, 16)
MASKS = ((3, 4, 5), (0, 1, 2))


def log(msg):
    print(time.strftime("%H:%M:%S"), msg, flush=True)


def letterbox(img, in_w, in_h):
    """The vision host's letterbox (detector.rs): returns HxWx3 float32 in 0..1, scale, pads."""
    h, w = img.shape[:2]
    scale = min(in_w / w, in_h / h)
    nw, nh = round(w * scale), round(h * scale)
    px, py = (in_w - min(nw, in_w)) // 2, (in_h - min(nh, in_h)) // 2
    out = np.full((in_h, in_w, 3), 0.5, np.float32)
    sy = np.clip((np.arange(min(nh, in_h)) + 0.5) / scale - 0.5, 0, h - 1)
    sx = np.clip((np.arange(min(nw, in_w)) + 0.5) / scale - 0.5, 0, w - 1)
    y0 = np.floor(sy).astype(int)
    x0 = np.floor(sx).astype(int)
    fy = (sy - y0)[:, None, None].astype(np.float32)
    fx = (sx - x0)[None, :, None].astype(np.float32)
    y1 = np.minimum(y0 + 1, h - 1)
    x1 = np.minimum(x0 + 1, w - 1)
    f = img.astype(np.float32) / 255.0
    top = f[y0][:, x0] * (1 - fx) + f[y0][:, x1] * fx
    bot = f[y1][:, x0] * (1 - fx) + f[y1][:, x1] * fx
    out[py : py + len(sy), px : px + len(sx)] = top * (1 - fy) + bot * fy
    return out, scale, px, py


def load_split(folder, in_w, in_h):
    """All images of a split, letterboxed (uint8, N×H×W×3), and their boxes in input pixels
    (cx, cy, w, h)."""
    images = sorted((folder / "images").glob("*.png"))
    if not images:
        raise SystemExit(f"no images under {folder}/images: run `vision-host yolo-dataset` first")
    xs = np.zeros((len(images), in_h, in_w, 3), np.uint8)
    boxes = []
    for i, path in enumerate(images):
        img = np.asarray(Image.open(path).convert("RGB"))
        lb, scale, px, py = letterbox(img, in_w, in_h)
        xs[i] = np.round(lb * 255).astype(np.uint8)
        h, w = img.shape[:2]
        rows = []
        label = folder / "labels" / (path.stem + ".txt")
        for line in label.read_text().splitlines() if label.exists() else []:
            parts = line.split()
            if len(parts) != 5:
                continue
            _, cx, cy, bw, bh = map(float, parts)
            rows.append([cx * w * scale + px, cy * h * scale + py, bw * w * scale, bh * h * scale])
        boxes.append(np.array(rows, np.float32).reshape(-1, 4))
        if (i + 1) % 1000 == 0:
            log(f"  loaded {i + 1}/{len(images)} from {folder.name}")
    return xs, boxes


def kmeans_anchors(boxes, k=6, seed=0, iters=100):
    """k-means on box sizes with 1 − IoU as the distance (YOLOv2/v3/v4), sorted by area."""
    wh = np.concatenate([b[:, 2:4] for b in boxes if len(b)], 0)
    rng = np.random.default_rng(seed)
    centres = wh[rng.choice(len(wh), k, replace=False)]
    for _ in range(iters):
        inter = np.minimum(wh[:, None, 0], centres[None, :, 0]) * np.minimum(wh[:, None, 1], centres[None, :, 1])
        iou = inter / (wh[:, None].prod(2) + centres[None].prod(2) - inter)
        assign = iou.argmax(1)
        new = np.array([np.median(wh[assign == j], 0) if (assign == j).any() else centres[j] for j in range(k)])
        if np.allclose(new, centres):
            break
        centres = new
    return centres[np.argsort(centres.prod(1))]


def augment(x, b, rng):
    """Flips and colour jitter (hue-preserving brightness/contrast/saturation). x: H×W×3 uint8."""
    h, w = x.shape[:2]
    x = x.astype(np.float32) / 255.0
    b = b.copy()
    if rng.random() < 0.5:
        x = x[:, ::-1]
        b[:, 0] = w - b[:, 0]
    if rng.random() < 0.5:
        x = x[::-1]
        b[:, 1] = h - b[:, 1]
    gain = rng.uniform(0.7, 1.3)
    bias = rng.uniform(-0.08, 0.08)
    sat = rng.uniform(0.7, 1.3)
    grey = x.mean(2, keepdims=True)
    x = grey + (x - grey) * sat
    x = np.clip(x * gain + bias + rng.normal(0, 0.01, x.shape).astype(np.float32), 0, 1)
    return np.ascontiguousarray(x.transpose(2, 0, 1)), b


def box_iou_wh(a, b):
    inter = torch.min(a[:, None, 0], b[None, :, 0]) * torch.min(a[:, None, 1], b[None, :, 1])
    return inter / (a[:, None].prod(2) + b[None].prod(2) - inter)


def ciou(p, t):
    """Complete IoU of boxes (cx, cy, w, h), elementwise."""
    p1, p2 = p[:, :2] - p[:, 2:] / 2, p[:, :2] + p[:, 2:] / 2
    t1, t2 = t[:, :2] - t[:, 2:] / 2, t[:, :2] + t[:, 2:] / 2
    inter = (torch.min(p2, t2) - torch.max(p1, t1)).clamp(min=0).prod(1)
    union = p[:, 2:].prod(1) + t[:, 2:].prod(1) - inter + 1e-9
    iou = inter / union
    c = (torch.max(p2, t2) - torch.min(p1, t1)).pow(2).sum(1) + 1e-9
    rho = (p[:, :2] - t[:, :2]).pow(2).sum(1)
    v = (4 / math.pi**2) * (torch.atan(t[:, 2] / (t[:, 3] + 1e-9)) - torch.atan(p[:, 2] / (p[:, 3] + 1e-9))).pow(2)
    with torch.no_grad():
        alpha = v / (1 - iou + v + 1e-9)
    return iou - rho / c - alpha * v, iou


def iou_xywh(a, b):
    """IoU matrix between (cx, cy, w, h) boxes a (N×4) and b (M×4)."""
    a1, a2 = a[:, None, :2] - a[:, None, 2:] / 2, a[:, None, :2] + a[:, None, 2:] / 2
    b1, b2 = b[None, :, :2] - b[None, :, 2:] / 2, b[None, :, :2] + b[None, :, 2:] / 2
    inter = (torch.min(a2, b2) - torch.max(a1, b1)).clamp(min=0).prod(2)
    return inter / (a[:, None, 2:].prod(2) + b[None, :, 2:].prod(2) - inter + 1e-9)


def decode(out, anchors, stride):
    """Raw head [B, 3(5+C), gh, gw] → boxes [B, 3, gh, gw, 4] in input pixels, and the logits
    [B, 3, gh, gw, 5+C]; the same formulas as the vision host's decode_head."""
    bsz, chn, gh, gw = out.shape
    p = out.view(bsz, 3, chn // 3, gh, gw).permute(0, 1, 3, 4, 2)
    gy, gx = torch.meshgrid(torch.arange(gh), torch.arange(gw), indexing="ij")
    sxy = torch.sigmoid(p[..., :2]) * SCALE_XY - 0.5 * (SCALE_XY - 1)
    cx = (gx + sxy[..., 0]) * stride
    cy = (gy + sxy[..., 1]) * stride
    wh = torch.exp(p[..., 2:4].clamp(-10, 6)) * anchors.view(1, 3, 1, 1, 2)
    return torch.stack([cx, cy, wh[..., 0], wh[..., 1]], -1), p


def loss_fn(outputs, targets, anchors):
    """YOLOv4 losses: CIoU box loss, objectness BCE (predictions overlapping a pillow by more
    than 0.7 are not counted as background), class BCE. A pillow is assigned to the cell of its
    centre in every head whose anchor matches its shape (IoU of sizes > 0.25), and always to the
    best-matching anchor."""
    device = outputs[0].device
    lbox = torch.zeros((), device=device)
    lobj = torch.zeros((), device=device)
    lcls = torch.zeros((), device=device)
    n_pos = 0
    all_t = [(i, t) for i, t in enumerate(targets) if len(t)]
    for k, (out, stride, mask) in enumerate(zip(outputs, STRIDES, MASKS)):
        head_anchors = anchors[list(mask)]
        boxes, p = decode(out, head_anchors, stride)
        bsz, _, gh, gw, _ = p.shape
        obj_t = torch.zeros(p.shape[:4], device=device)
        ignore = torch.zeros(p.shape[:4], dtype=torch.bool, device=device)
        pb, tb, pc = [], [], []
        for i, t in all_t:
            with torch.no_grad():
                ious = iou_xywh(boxes[i].reshape(-1, 4), t).max(1).values.view(3, gh, gw)
                ignore[i] |= ious > 0.7
            shape_iou = box_iou_wh(t[:, 2:4], anchors)  # n × 6
            best = shape_iou.argmax(1)
            for j in range(len(t)):
                gx = int(t[j, 0].clamp(0, gw * stride - 1) // stride)
                gy = int(t[j, 1].clamp(0, gh * stride - 1) // stride)
                for a_local, a in enumerate(mask):
                    if a == int(best[j]) or shape_iou[j, a] > 0.25:
                        obj_t[i, a_local, gy, gx] = 1.0
                        pb.append(boxes[i, a_local, gy, gx])
                        tb.append(t[j])
                        pc.append(p[i, a_local, gy, gx, 5:])
        if pb:
            c, _ = ciou(torch.stack(pb), torch.stack(tb))
            lbox = lbox + (1 - c).sum()
            cls = torch.stack(pc)
            lcls = lcls + F.binary_cross_entropy_with_logits(cls, torch.ones_like(cls), reduction="sum")
            n_pos += len(pb)
        weight = (~ignore | (obj_t > 0)).float()
        lobj = lobj + (F.binary_cross_entropy_with_logits(p[..., 4], obj_t, reduction="none") * weight).sum()
    bsz = outputs[0].shape[0]
    return (3.0 * lbox / max(n_pos, 1) + lobj / bsz + lcls / max(n_pos, 1)), n_pos


@torch.no_grad()
def evaluate(model, xs, boxes, anchors, conf=0.6, batch=64):
    """Precision, recall and mean IoU of matched boxes at `conf` (greedy NMS 0.45)."""
    model.eval()
    tp = fp = fn = 0
    ious = []
    for s in range(0, len(xs), batch):
        x = torch.from_numpy(xs[s : s + batch]).float().div(255).permute(0, 3, 1, 2)
        outs = model(x)
        dets = [[] for _ in range(len(x))]
        for out, stride, mask in zip(outs, STRIDES, MASKS):
            b, p = decode(out, anchors[list(mask)], stride)
            score = torch.sigmoid(p[..., 4]) * torch.sigmoid(p[..., 5:]).max(-1).values
            for i in range(len(x)):
                keep = score[i] >= conf
                dets[i].append(torch.cat([b[i][keep], score[i][keep][:, None]], 1))
        for i, d in enumerate(dets):
            d = torch.cat(d, 0)
            d = d[d[:, 4].argsort(descending=True)]
            kept = []
            for row in d:
                if all(iou_xywh(row[None, :4], k[None, :4])[0, 0] <= 0.45 for k in kept):
                    kept.append(row)
            gt = torch.from_numpy(boxes[s + i])
            used = set()
            for row in kept:
                if len(gt):
                    iou = iou_xywh(row[None, :4], gt)[0]
                    j = int(iou.argmax())
                    if iou[j] >= 0.5 and j not in used:
                        used.add(j)
                        tp += 1
                        ious.append(float(iou[j]))
                        continue
                fp += 1
            fn += len(gt) - len(used)
    model.train()
    precision = tp / max(tp + fp, 1)
    recall = tp / max(tp + fn, 1)
    return precision, recall, (float(np.mean(ious)) if ious else 0.0)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, required=True, help="folder with train/ and val/ from vision-host yolo-dataset")
    ap.add_argument("--out", type=Path, required=True, help="checkpoints and the training log")
    ap.add_argument("--width", type=float, default=0.5, help="channel width multiplier (1.0 = original)")
    ap.add_argument("--input-w", type=int, default=224)
    ap.add_argument("--input-h", type=int, default=160)
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--lr", type=float, default=2e-3)
    ap.add_argument("--minutes", type=float, default=60, help="training time budget (wall)")
    ap.add_argument("--epochs", type=int, default=0, help="a fixed epoch count (bit-reproducible) instead of the time budget")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--seed", type=int, default=20261215)
    ap.add_argument("--resume", action="store_true", help="continue from OUT/last.pt if present")
    args = ap.parse_args()
    if args.input_w % 32 or args.input_h % 32:
        raise SystemExit("--input-w and --input-h must be multiples of 32")
    torch.set_num_threads(args.threads)
    args.out.mkdir(parents=True, exist_ok=True)

    log(f"loading {args.data}")
    xtr, btr = load_split(args.data / "train", args.input_w, args.input_h)
    xva, bva = load_split(args.data / "val", args.input_w, args.input_h)
    log(f"train {len(xtr)} images / {sum(map(len, btr))} pillows, val {len(xva)} / {sum(map(len, bva))}")

    last = args.out / "last.pt"
    state = torch.load(last, weights_only=False) if args.resume and last.exists() else None
    if state and state.get("done") and (args.epochs or state.get("spent_s", 0.0) >= args.minutes * 60):
        log(f"{last} is a finished run; nothing to do (a larger --minutes continues it)")
        return
    random.seed(args.seed)
    np.random.seed(args.seed)
    torch.manual_seed(args.seed)
    anchors = (
        torch.tensor(state["anchors"])
        if state
        else torch.from_numpy(kmeans_anchors(btr, seed=args.seed)).float()
    )
    log("anchors (input px): " + ", ".join(f"{w:.1f}x{h:.1f}" for w, h in anchors.tolist()))
    model = YoloV4Tiny(1, args.width)
    model.init_biases()
    opt = torch.optim.AdamW(model.parameters(), lr=args.lr, weight_decay=5e-4)
    epoch, best, epochs = 0, -1.0, args.epochs
    spent_s = 0.0
    history = []
    if state:
        model.load_state_dict(state["model"])
        opt.load_state_dict(state["opt"])
        epoch, best, epochs, history = state["epoch"], state["best"], state["epochs"], state["history"]
        torch.set_rng_state(state["torch_rng"])
        np.random.set_state(state["np_rng"])
        log(f"resumed at epoch {epoch}/{epochs}")
    steps_per_epoch = math.ceil(len(xtr) / args.batch)
    started = time.time()

    def save(path, done=False):
        torch.save(
            {
                "model": model.state_dict(),
                "opt": opt.state_dict(),
                "epoch": epoch,
                "epochs": epochs,
                "best": best,
                "history": history,
                "anchors": anchors.tolist(),
                "width": args.width,
                "input": [args.input_w, args.input_h],
                "seed": args.seed,
                "torch_rng": torch.get_rng_state(),
                "np_rng": np.random.get_state(),
                "spent_s": spent_s,
                "done": done,
            },
            path.with_suffix(".tmp"),
        )
        os.replace(path.with_suffix(".tmp"), path)

    # The learning-rate schedule runs on the time budget (cosine over --minutes of training,
    # summed over resumed runs), so a machine busy with other work still ends on schedule;
    # --epochs N instead makes it a fixed, bit-reproducible step schedule.
    budget_s = args.minutes * 60
    spent_s = state.get("spent_s", 0.0) if state else 0.0
    while True:
        if epochs and epoch >= epochs:
            break
        if not epochs and spent_s >= budget_s:
            break
        # one generator per epoch: a resumed run sees the same batches as an uninterrupted one
        rng = np.random.default_rng([args.seed, epoch])
        order = rng.permutation(len(xtr))
        model.train()
        t0 = time.time()
        total, seen = 0.0, 0
        for step in range(steps_per_epoch):
            idx = order[step * args.batch : (step + 1) * args.batch]
            xb, tb = zip(*(augment(xtr[i], btr[i], rng) for i in idx))
            x = torch.from_numpy(np.stack(xb))
            targets = [torch.from_numpy(t) for t in tb]
            if epochs:
                progress = (epoch * steps_per_epoch + step) / (epochs * steps_per_epoch)
            else:
                progress = min(1.0, (spent_s + time.time() - t0) / budget_s)
            warm = min(1.0, (epoch * steps_per_epoch + step + 1) / 200)
            for g in opt.param_groups:
                g["lr"] = args.lr * warm * (0.02 + 0.98 * 0.5 * (1 + math.cos(math.pi * progress)))
            loss, _ = loss_fn(model(x), targets, anchors)
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), 10.0)
            opt.step()
            total += float(loss.detach()) * len(idx)
            seen += len(idx)
        epoch += 1
        p, r, miou = evaluate(model, xva, bva, anchors)
        spent_s += time.time() - t0
        score = (2 * p * r / max(p + r, 1e-9)) * miou
        history.append({"epoch": epoch, "loss": total / seen, "precision": p, "recall": r, "iou": miou, "s": time.time() - t0, "lr": opt.param_groups[0]["lr"]})
        log(f"epoch {epoch}: loss {total / seen:.3f}  val P {p:.4f} R {r:.4f} IoU {miou:.4f}  ({time.time() - t0:.0f} s, {spent_s / 60:.1f}/{budget_s / 60:.0f} min)")
        if score > best:
            best = score
            save(args.out / "best.pt")
        finished = (epochs and epoch >= epochs) or (not epochs and spent_s >= budget_s)
        save(last, done=bool(finished))
        (args.out / "history.json").write_text(json.dumps(history, indent=1))
    log(f"done in {(time.time() - started) / 60:.1f} min (this run); best val F1×IoU {best:.4f}")


if __name__ == "__main__":
    main()
