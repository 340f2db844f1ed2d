#!/usr/bin/env python3
"""Issue 13's band bars over rendered band scenes, from benchvision's output.

Each scene is a folder of `benchvision render --preset band ... --out scene/`
with benchvision's track output in `scene/ours.jsonl`
(`benchvision track --rig scene/rig.toml --input top=scene/frames
--out scene/ours.jsonl`). Prints, over all the scenes' frames: the share
found (status `tracked`), the Hausdorff distance to the true centreline
(95th percentile over frames with at most 20 % of the band hidden, and the
worst), the median over frames of the mean distance of the reported nodes
to the truth, the worst IoU of the enclosed areas, the share of peg states
(inside, touched) right, and the share of nodes within 2σ of the truth (σ
the larger diagonal entry of the node's covariance).

    target/py-baseline/bin/python scripts/band_bars.py scene1/ scene2/ ...

The venv is scripts/baseline_tracker.py's (opencv-contrib-python-headless
4.6.0.66, numpy 1.26.4).
"""
import json
import re
import sys

import cv2
import numpy as np


def densified(points, step=0.5e-3):
    """The closed polyline `points` with a vertex at least every `step` m."""
    points = np.asarray(points)
    out = []
    for a, b in zip(points, np.roll(points, -1, 0)):
        pieces = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        out.extend(a + (b - a) * (k / pieces) for k in range(pieces))
    return np.array(out)


def distance_to_loop(point, loop):
    """Distance from `point` to the closed polyline `loop`, metres."""
    a = loop
    along = np.roll(loop, -1, 0) - a
    t = np.clip(((point - a) * along).sum(1) / np.maximum((along * along).sum(1), 1e-18), 0, 1)
    return np.sqrt((((a + along * t[:, None]) - point) ** 2).sum(1)).min()


def iou(a, b, resolution=2e-4):
    """Intersection over union of the areas two closed loops enclose."""
    low = np.minimum(a.min(0), b.min(0)) - 0.01
    size = ((np.maximum(a.max(0), b.max(0)) - low) / resolution).astype(int) + 40
    mask_a = np.zeros((size[1], size[0]), np.uint8)
    mask_b = mask_a.copy()
    cv2.fillPoly(mask_a, [((a - low) / resolution).astype(np.int32)], 1)
    cv2.fillPoly(mask_b, [((b - low) / resolution).astype(np.int32)], 1)
    return (mask_a & mask_b).sum() / max((mask_a | mask_b).sum(), 1)


def main(scenes):
    hausdorff, means, ious = [], [], []
    frames = found = pegs_right = peg_checks = within = nodes = 0
    for scene in scenes:
        ours = {}
        for line in open(f"{scene}/ours.jsonl"):
            record = json.loads(line)
            ours[record["frame"]] = record.get("band")
        # The pegs: the inline tables of the rig's `[band] pegs`.
        pegs = re.findall(r'\{\s*name = "([^"]+)"', open(f"{scene}/rig.toml").read())
        for line in open(f"{scene}/truth_band.jsonl"):
            truth = json.loads(line)
            frames += 1
            band = ours.get(truth["frame"])
            if not band or band.get("status") != "tracked":
                print(f"{scene} frame {truth['frame']}: not tracked")
                continue
            found += 1
            true_loop = np.array(truth["band"]["points"])
            estimate = np.array(band["points"])
            off = np.array([distance_to_loop(p, true_loop) for p in estimate])
            back = max(distance_to_loop(p, estimate) for p in densified(true_loop)[::4])
            if truth["visible_fraction"] >= 0.8:
                hausdorff.append(1e3 * max(off.max(), back))
            means.append(1e3 * off.mean())
            ious.append(iou(estimate, true_loop))
            for peg in pegs:
                peg_checks += 2
                pegs_right += (peg in truth["band"]["pegs_inside"]) == (peg in band["pegs_inside"])
                pegs_right += (peg in truth["band"]["pegs_touched"]) == (peg in band["pegs_touched"])
            for distance, covariance in zip(off, band["covariance"]):
                nodes += 1
                within += distance <= 2 * np.sqrt(max(covariance[0], covariance[2]))
    if not found:
        print(f"frames {frames}, none tracked")
        return
    hausdorff = np.array(hausdorff)
    print(
        f"frames {frames}, found {found} ({100 * found / frames:.1f} %); "
        f"Hausdorff p95 (≤ 20 % hidden) {np.percentile(hausdorff, 95):.2f} mm, "
        f"worst {hausdorff.max():.2f} mm; mean distance median {np.median(means):.3f} mm; "
        f"IoU worst {min(ious):.4f} ({sum(i >= 0.98 for i in ious)} of {found} ≥ 0.98); "
        f"peg states right {100 * pegs_right / max(peg_checks, 1):.1f} %; "
        f"within 2σ {100 * within / nodes:.1f} %"
    )


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1:])
