"""Make the checkerboard calibration fixture of trajx-geometry, with OpenCV's result.

Synthesises checkerboard corner sets of a known camera (intrinsics and Brown-Conrady distortion),
adds Gaussian noise of 0.1 px, runs OpenCV's calibrateCamera on exactly those corners, and writes
truth, corners and OpenCV's result to JSON. Run once; the Rust test compares against the file:

    .venv/bin/python crates/trajx-geometry/scripts/make_calibration_fixture.py \
        fixtures/geometry/checkerboard_opencv.json

Installs opencv-python-headless from PyPI into the running Python if it is missing.
"""

import importlib
import json
import subprocess
import sys


def need(module, package):
    try:
        return importlib.import_module(module)
    except ImportError:
        subprocess.check_call([sys.executable, "-m", "pip", "install", package])
        return importlib.import_module(module)


cv2 = need("cv2", "opencv-python-headless")
np = need("numpy", "numpy")

SEED = 20261213
NOISE_PX = 0.1
WIDTH, HEIGHT = 1920, 1080
K = np.array([[1400.0, 0.0, 955.0], [0.0, 1390.0, 545.0], [0.0, 0.0, 1.0]])
DIST = np.array([-0.28, 0.09, 0.0008, -0.0005, -0.01])  # k1 k2 p1 p2 k3
COLS, ROWS, SQUARE_M = 9, 6, 0.1
N_VIEWS = 15


def main(out_path):
    rng = np.random.default_rng(SEED)
    board = np.array(
        [[c * SQUARE_M, r * SQUARE_M, 0.0] for r in range(ROWS) for c in range(COLS)]
    )
    centre = board.mean(axis=0)
    views = []
    while len(views) < N_VIEWS:
        # Board tilted by up to 40 degrees about x and y, turned up to 30 about z, 1.2-3 m away,
        # anywhere in the field of view.
        ax, ay = np.radians(rng.uniform(-40, 40, size=2))
        az = np.radians(rng.uniform(-30, 30))
        rot, _ = cv2.Rodrigues(np.array([ax, ay, az]))
        z = rng.uniform(1.2, 3.0)
        x = rng.uniform(-0.5, 0.5) * z
        y = rng.uniform(-0.3, 0.3) * z
        t = np.array([x, y, z]) - rot @ centre
        rvec, _ = cv2.Rodrigues(rot)
        img, _ = cv2.projectPoints(board, rvec, t, K, DIST)
        img = img.reshape(-1, 2)
        cam = (rot @ board.T).T + t
        margin = 10
        if (
            (cam[:, 2] <= 0).any()
            or (img[:, 0] < margin).any()
            or (img[:, 0] > WIDTH - 1 - margin).any()
            or (img[:, 1] < margin).any()
            or (img[:, 1] > HEIGHT - 1 - margin).any()
        ):
            continue
        noisy = img + rng.normal(0.0, NOISE_PX, size=img.shape)
        # OpenCV takes float32 corners: store exactly what it sees.
        noisy = noisy.astype(np.float32)
        views.append(
            {
                "object_points": board[:, :2].tolist(),
                "image_points": noisy.astype(np.float64).tolist(),
                "true_rvec": rvec.ravel().tolist(),
                "true_tvec": t.tolist(),
            }
        )
    obj = [np.array(board, np.float32) for _ in views]
    imgp = [np.array(v["image_points"], np.float32).reshape(-1, 1, 2) for v in views]
    criteria = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, sys.float_info.epsilon)
    rms, k, dist, rvecs, tvecs = cv2.calibrateCamera(
        obj, imgp, (WIDTH, HEIGHT), None, None, criteria=criteria
    )
    result = {
        "made_by": "crates/trajx-geometry/scripts/make_calibration_fixture.py",
        "opencv_version": cv2.__version__,
        "numpy_version": np.__version__,
        "seed": SEED,
        "noise_px": NOISE_PX,
        "image_width_px": WIDTH,
        "image_height_px": HEIGHT,
        "truth": {
            "fx_px": K[0, 0],
            "fy_px": K[1, 1],
            "cx_px": K[0, 2],
            "cy_px": K[1, 2],
            "dist_k1_k2_p1_p2_k3": DIST.tolist(),
        },
        "views": views,
        "opencv": {
            "flags": "default (k1 k2 p1 p2 k3, fx fy cx cy, no skew)",
            "criteria": "COUNT+EPS, 200, DBL_EPSILON",
            "rms_px": rms,
            "fx_px": k[0, 0],
            "fy_px": k[1, 1],
            "cx_px": k[0, 2],
            "cy_px": k[1, 2],
            "dist_k1_k2_p1_p2_k3": dist.ravel()[:5].tolist(),
            "rvecs": [r.ravel().tolist() for r in rvecs],
            "tvecs": [t.ravel().tolist() for t in tvecs],
        },
    }
    with open(out_path, "w") as f:
        json.dump(result, f, indent=1)
    print(f"wrote {out_path}: {len(views)} views, OpenCV rms {rms:.4f} px, fx {k[0,0]:.3f}, fy {k[1,1]:.3f}")


if __name__ == "__main__":
    main(sys.argv[1])
