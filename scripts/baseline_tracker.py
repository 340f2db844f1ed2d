#!/usr/bin/env python3
"""Baseline tracker: the same work as `benchvision track`, in plain Python/OpenCV 4.6.

A careful, conventional OpenCV pipeline, used as the speed (and accuracy)
reference for benchvision. See BENCHMARKS.md.

    baseline_tracker.py --rig-dir DIR --frames DIR/frames --out poses.jsonl [--threads 1]

Per frame: cv2.imread, grayscale; one cv2.aruco.detectMarkers per dictionary
(CORNER_REFINE_SUBPIX, small window); ChArUco corners with
cv2.aruco.interpolateCornersCharuco given K and the distortion, re-refined with
cv2.cornerSubPix in a small window; board pose by solvePnP (IPPE, then
ITERATIVE from it); every marker_square target by one joint solvePnP over all
corners of its detected markers (at least 2 markers); then
table_from_target = inv(camera_from_table) * camera_from_target.

Output: the contract's JSON Lines (docs/interface.md section 2), one object per
frame; covariance is 36 zeros (this baseline estimates none). The camera's own
pose (table_from_camera) is written too, as the contract allows.

Only `charuco` (layout "opencv": OpenCV 4.6's own CharucoBoard) and
`marker_square` targets, and the rig's first camera, are supported.
"""

import argparse
import json
import math
import os
import sys
import tomllib

import cv2
import numpy as np

ARUCO = cv2.aruco

# cornerRefinementWinSize of detectMarkers (half-size: the window is 2w+1).
# The 4.6 SUBPIX window is fixed; keep it small so it does not snap to a
# neighbouring module corner (opencv-4.6-pitfalls.md item 5).
MARKER_SUBPIX_WIN = 3
# Half-size of the cornerSubPix window re-refining the ChArUco corners
# (pitfalls item 4: 4.6's own refinement is biased).
CHARUCO_SUBPIX_WIN = (2, 2)
SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 40, 0.001)
# OpenCV 4.6 drops the smaller of two nested candidates closer than this rate
# times the perimeter; the default 0.05 then keeps the outline of a marker's
# white quiet zone (one module wide, on a darker background) instead of the
# black border, and 4x4 markers (large modules) are never decoded.
MIN_MARKER_DISTANCE_RATE = 0.025
# OpenCV's default, kept. On a far board (markers about 20 px) 5 or 3 separate
# the table's markers from the chess squares they touch and find the board in
# every frame, but make detectMarkers 2.5-4.7x slower.
ADAPTIVE_THRESH_CONSTANT = 7
# cv2.aruco.refineDetectedMarkers on the board's markers (finds board markers
# among the rejected candidates).
REFINE_BOARD_MARKERS = True
MIN_CHARUCO_CORNERS = 6
MIN_SQUARE_MARKERS = 2
IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg")


def die(message):
    print(f"baseline_tracker: {message}", file=sys.stderr)
    sys.exit(2)


def read_intrinsics(path):
    fs = cv2.FileStorage(path, cv2.FILE_STORAGE_READ)
    if not fs.isOpened():
        die(f"{path}: cannot open intrinsics")
    k = fs.getNode("camera_matrix").mat()
    d = fs.getNode("distortion_coefficients").mat()
    fs.release()
    if k is None or k.shape != (3, 3):
        die(f"{path}: camera_matrix is not 3x3")
    d = np.zeros((1, 5)) if d is None else d.reshape(1, -1).astype(np.float64)
    return k.astype(np.float64), d


def dictionary(name):
    if not hasattr(ARUCO, name):
        die(f"unknown dictionary {name}")
    return ARUCO.getPredefinedDictionary(getattr(ARUCO, name))


def marker_square_object_points(target):
    """Corners (OpenCV order) of every marker of a marker_square, by id."""
    h = float(target["side"]) / 2.0
    l2 = float(target["marker_length"]) / 2.0
    centres = [(h, h), (-h, h), (-h, -h), (h, -h)]
    offsets = [(-l2, l2), (l2, l2), (l2, -l2), (-l2, -l2)]
    points = {}
    for marker_id, (cx, cy) in zip(target["ids"], centres):
        points[int(marker_id)] = np.array(
            [[cx + ox, cy + oy, 0.0] for ox, oy in offsets], dtype=np.float64)
    return points


def load_rig(rig_dir):
    path = os.path.join(rig_dir, "rig.toml")
    try:
        with open(path, "rb") as f:
            rig = tomllib.load(f)
    except OSError as e:
        die(f"{path}: {e}")
    reference = rig.get("reference")
    cameras = rig.get("camera", [])
    if not cameras:
        die(f"{path}: no [[camera]]")
    camera = cameras[0]
    k, d = read_intrinsics(os.path.join(rig_dir, camera["intrinsics"]))
    board = None
    squares = []
    dictionaries = {}  # dictionary name -> dictionary object
    for target in rig.get("target", []):
        name = target["dictionary"]
        dictionaries.setdefault(name, dictionary(name))
        if target["kind"] == "charuco":
            if target.get("layout", "opencv") != "opencv":
                die(f"{path}: target {target['name']}: only layout = \"opencv\" "
                    "(OpenCV 4.6's CharucoBoard) is supported")
            if target["name"] != reference:
                die(f"{path}: the ChArUco board must be the reference")
            sx, sy = target["squares"]
            board = {
                "name": target["name"],
                "dictionary": name,
                "board": ARUCO.CharucoBoard_create(
                    int(sx), int(sy), float(target["square_length"]),
                    float(target["marker_length"]), dictionaries[name]),
            }
        elif target["kind"] == "marker_square":
            squares.append({
                "name": target["name"],
                "dictionary": name,
                "points": marker_square_object_points(target),
            })
        else:
            die(f"{path}: target kind {target['kind']} not supported")
    if board is None:
        die(f"{path}: no charuco reference target")
    return {"reference": reference, "camera": camera["name"], "K": k, "D": d,
            "board": board, "squares": squares, "dictionaries": dictionaries}


def solve_planar_pnp(obj, img, k, d):
    """IPPE, then Levenberg-Marquardt from it. Returns (R, t, rms_px) or None."""
    obj = np.ascontiguousarray(obj, dtype=np.float64).reshape(-1, 3)
    img = np.ascontiguousarray(img, dtype=np.float64).reshape(-1, 2)
    ok, rvec, tvec = cv2.solvePnP(obj, img, k, d, flags=cv2.SOLVEPNP_IPPE)
    if not ok:
        return None
    ok, rvec, tvec = cv2.solvePnP(obj, img, k, d, rvec, tvec, useExtrinsicGuess=True,
                                  flags=cv2.SOLVEPNP_ITERATIVE)
    if not ok:
        return None
    projected, _ = cv2.projectPoints(obj, rvec, tvec, k, d)
    rms = float(np.sqrt(np.mean(np.sum((projected.reshape(-1, 2) - img) ** 2, axis=1))))
    r, _ = cv2.Rodrigues(rvec)
    return r, tvec.reshape(3), rms


def not_collinear(points):
    centred = points - points.mean(axis=0)
    s = np.linalg.svd(centred, compute_uv=False)
    return s[1] > 1e-3 * s[0]


def quaternion_xyzw(r):
    """Unit quaternion [x, y, z, w] (w >= 0) of a rotation matrix (Shepperd)."""
    m = r
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        w, x, y, z = 0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2]) * 2
        w, x, y, z = (m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s
    elif m[1, 1] > m[2, 2]:
        s = math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2]) * 2
        w, x, y, z = (m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s
    else:
        s = math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1]) * 2
        w, x, y, z = (m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s
    q = np.array([x, y, z, w])
    q /= np.linalg.norm(q)
    if q[3] < 0:
        q = -q
    return [float(v) for v in q]


def pose_record(parent, child, r, t, camera, residual):
    return {"parent": parent, "child": child,
            "translation": [float(v) for v in t],
            "rotation": quaternion_xyzw(r),
            "covariance": [0.0] * 36,
            "cameras": [camera], "residual_px": residual}


def detect_all(gray, rig, params):
    """One detectMarkers per dictionary: name -> {id: 4x2 corners} (unique ids only),
    plus the raw (corners, ids) for the board's dictionary."""
    found = {}
    raw = {}
    for name, dict_ in rig["dictionaries"].items():
        corners, ids, rejected = ARUCO.detectMarkers(gray, dict_, parameters=params)
        if REFINE_BOARD_MARKERS and name == rig["board"]["dictionary"] and ids is not None:
            corners, ids, _, _ = ARUCO.refineDetectedMarkers(
                gray, rig["board"]["board"], corners, ids, rejected, rig["K"], rig["D"],
                parameters=params)
        raw[name] = (corners, ids)
        by_id = {}
        duplicated = set()
        if ids is not None:
            for c, i in zip(corners, ids.ravel()):
                i = int(i)
                if i in by_id:
                    duplicated.add(i)
                by_id[i] = c.reshape(4, 2).astype(np.float64)
        for i in duplicated:  # a repeated id is ambiguous: use neither
            del by_id[i]
        found[name] = by_id
    return found, raw


def board_pose(gray, rig, raw):
    board = rig["board"]
    corners, ids = raw[board["dictionary"]]
    if ids is None or len(ids) == 0:
        return None
    n, ch_corners, ch_ids = ARUCO.interpolateCornersCharuco(
        corners, ids, gray, board["board"], cameraMatrix=rig["K"], distCoeffs=rig["D"])
    if ch_ids is None or n < MIN_CHARUCO_CORNERS:
        return None
    ch_corners = cv2.cornerSubPix(gray, ch_corners.astype(np.float32), CHARUCO_SUBPIX_WIN,
                                  (-1, -1), SUBPIX_CRITERIA)
    obj = np.asarray(board["board"].chessboardCorners, dtype=np.float64)[ch_ids.ravel()]
    if not not_collinear(obj[:, :2]):
        return None
    return solve_planar_pnp(obj, ch_corners, rig["K"], rig["D"])


def square_pose(square, found, rig):
    detected = found[square["dictionary"]]
    ids = [i for i in square["points"] if i in detected]
    if len(ids) < MIN_SQUARE_MARKERS:
        return None
    obj = np.concatenate([square["points"][i] for i in ids])
    img = np.concatenate([detected[i] for i in ids])
    return solve_planar_pnp(obj, img, rig["K"], rig["D"])


def track_frame(gray, rig, params):
    found, raw = detect_all(gray, rig, params)
    table = board_pose(gray, rig, raw)
    if table is None:
        return []  # no reference: nothing can be reported in its frame
    r_ct, t_ct, rms_table = table
    r_tc = r_ct.T  # table_from_camera
    t_tc = -r_ct.T @ t_ct
    camera = rig["camera"]
    parent = rig["reference"]
    poses = [pose_record(parent, camera, r_tc, t_tc, camera, rms_table)]
    for square in rig["squares"]:
        result = square_pose(square, found, rig)
        if result is None:
            continue
        r_cx, t_cx, rms = result
        poses.append(pose_record(parent, square["name"], r_tc @ r_cx, r_tc @ t_cx + t_tc,
                                 camera, rms))
    return poses


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rig-dir", required=True, help="folder with rig.toml and the intrinsics")
    ap.add_argument("--frames", required=True, help="folder of PNG/JPEG frames (file-name order)")
    ap.add_argument("--out", required=True, help="output JSON Lines")
    ap.add_argument("--threads", type=int, default=None,
                    help="cv2.setNumThreads (default: OpenCV's own choice)")
    args = ap.parse_args()
    if args.threads is not None:
        cv2.setNumThreads(args.threads)

    rig = load_rig(args.rig_dir)
    params = ARUCO.DetectorParameters_create()
    params.cornerRefinementMethod = ARUCO.CORNER_REFINE_SUBPIX
    params.cornerRefinementWinSize = MARKER_SUBPIX_WIN
    params.minMarkerDistanceRate = MIN_MARKER_DISTANCE_RATE
    params.adaptiveThreshConstant = ADAPTIVE_THRESH_CONSTANT

    try:
        names = sorted(f for f in os.listdir(args.frames) if f.lower().endswith(IMAGE_EXTENSIONS))
    except OSError as e:
        die(f"{args.frames}: {e}")
    if not names:
        die(f"{args.frames}: no PNG/JPEG frames")

    with open(args.out, "w") as out:
        for index, name in enumerate(names):
            path = os.path.join(args.frames, name)
            image = cv2.imread(path, cv2.IMREAD_COLOR)
            if image is None:
                print(f"baseline_tracker: {path}: unreadable image, skipped", file=sys.stderr)
                continue
            gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
            poses = track_frame(gray, rig, params)
            out.write(json.dumps({"frame": index, "stamp": float(index), "poses": poses}) + "\n")


if __name__ == "__main__":
    main()
