#!/usr/bin/env python3
"""The plain OpenCV 4.6 band: what a user would write without benchvision.

On a rendered band scene (`benchvision render --preset band ... --out scene/`):
cv2.inRange with the rig's color_hsv, a 3×3 close, every band-coloured
contour (the pegs' tops cut the ring into pieces) mapped onto the band's
plane with the TRUE board pose from truth_band.jsonl (the plain approach's
best case: its own board pose could only be worse), taken as the band.
Prints per frame, and in all, the Hausdorff distance to the true centreline
less half the band's width (the contours are the band's edges).

    target/py-baseline/bin/python scripts/opencv_band_baseline.py scene/ [ours.jsonl]

With `ours.jsonl` (`benchvision track --rig scene/rig.toml --input
top=scene/frames --out ours.jsonl`), benchvision's centrelines on the same
frames are scored with the same distance (no half-width: they are
centrelines), frames not `tracked` counted as lost.

The venv is scripts/baseline_tracker.py's (opencv-contrib-python-headless
4.6.0.66, numpy 1.26.4).
"""
import json
import re
import sys

import cv2
import numpy as np


def rotation_from_xyzw(q):
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def densified(points, step=0.0005):
    points = np.array(points)
    out = []
    for i in range(len(points)):
        a, b = points[i], points[(i + 1) % len(points)]
        n = max(1, int(np.linalg.norm(b - a) / step))
        out.extend(a + (b - a) * k / n for k in range(n))
    return np.array(out)


def nearest(from_points, to_points):
    return np.array([np.sqrt(((to_points - p) ** 2).sum(1)).min() for p in from_points])


def score_ours(scene, ours_path):
    ours = {}
    for line in open(ours_path):
        record = json.loads(line)
        ours[record["frame"]] = record.get("band")
    errors, lost = [], 0
    for line in open(f"{scene}/truth_band.jsonl"):
        truth = json.loads(line)
        band = ours.get(truth["frame"])
        if not band or band.get("status") != "tracked":
            lost += 1
            continue
        true_band = densified(truth["band"]["points"])
        estimate = densified(band["points"])
        errors.append(1000 * max(nearest(estimate[::4], true_band).max(),
                                 nearest(true_band[::4], estimate).max()))
    print(f"benchvision: tracked {len(errors)}, lost {lost}, "
          f"over 3 mm {sum(e > 3 for e in errors)}, "
          f"worst {max(errors):.2f} mm" if errors else "benchvision: nothing tracked")


def main(scene):
    rig = open(f"{scene}/rig.toml").read()
    ranges = json.loads(re.search(r"color_hsv = (\[.*\])", rig).group(1))
    height = float(re.search(r"^height = ([0-9.e-]+)", rig, re.M).group(1))
    width = float(re.search(r"^width = ([0-9.e-]+)", rig, re.M).group(1))
    calibration = cv2.FileStorage(f"{scene}/top.yaml", cv2.FILE_STORAGE_READ)
    camera_matrix = calibration.getNode("camera_matrix").mat()
    distortion = calibration.getNode("distortion_coefficients").mat()
    errors = []
    for line in open(f"{scene}/truth_band.jsonl"):
        truth = json.loads(line)
        frame = truth["frame"]
        pose = next(p for p in truth["poses"] if p["child"] == "top")
        rotation = rotation_from_xyzw(pose["rotation"])
        centre = np.array(pose["translation"])
        hsv = cv2.cvtColor(cv2.imread(f"{scene}/frames/{frame:06d}.png"), cv2.COLOR_BGR2HSV)
        mask = None
        for low, high in ranges:
            part = cv2.inRange(hsv, np.array(low), np.array(high))
            mask = part if mask is None else mask | part
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (3, 3))
        mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, kernel)
        contours, _ = cv2.findContours(mask, cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
        contours = [c for c in contours if cv2.contourArea(c) > 20]
        if not contours:
            errors.append(None)
            print(frame, "no band-coloured contour")
            continue
        pixels = np.vstack([c[:, 0, :] for c in contours]).astype(np.float64)
        normalised = cv2.undistortPoints(pixels.reshape(-1, 1, 2), camera_matrix, distortion)
        rays = (rotation @ np.c_[normalised.reshape(-1, 2), np.ones(len(pixels))].T).T
        scale = (height - centre[2]) / rays[:, 2]
        on_plane = centre[None, :2] + rays[:, :2] * scale[:, None]
        true_band = densified(truth["band"]["points"])
        hausdorff = max(nearest(on_plane[::3], true_band).max(),
                        nearest(true_band[::6], on_plane).max())
        error_mm = 1000 * (hausdorff - 0.5 * width)
        errors.append(error_mm)
        print(frame, f"Hausdorff {error_mm:.1f} mm")
    measured = [e for e in errors if e is not None]
    print(f"frames {len(errors)}, none found {errors.count(None)}, "
          f"over 3 mm {sum(e > 3 for e in measured)}, "
          f"worst {max(measured):.1f} mm" if measured else "no frame measured")


if __name__ == "__main__":
    main(sys.argv[1])
    if len(sys.argv) > 2:
        score_ours(sys.argv[1], sys.argv[2])
