"""Check that the environment ends with exactly one working OpenCV contrib build.

Exit 0 when ``cv2`` imports, has the expected version, has contrib modules, can run SIFT and
USAC_MAGSAC, and has (``--gui``) or has not (default) a GUI backend. Prints what it found.
"""
from __future__ import annotations

import argparse
import sys


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--opencv", required=True, help="expected wheel version, e.g. 5.1.0.95")
    ap.add_argument("--gui", action="store_true", help="expect the GUI build")
    a = ap.parse_args()
    import cv2
    import numpy as np

    problems = []
    want = ".".join(a.opencv.split(".")[:3])
    if cv2.__version__ != want:
        problems.append(f"cv2 {cv2.__version__}, expected {want}")
    if not hasattr(cv2, "xfeatures2d") or not hasattr(cv2, "ximgproc"):
        problems.append("cv2 has no contrib modules (xfeatures2d/ximgproc): opencv-python overwrote it")
    ui = cv2.currentUIFramework() if hasattr(cv2, "currentUIFramework") else "?"
    if a.gui and not ui:
        problems.append("cv2 is a headless build but --gui was asked for")
    if not a.gui and ui:
        problems.append(f"cv2 has GUI framework {ui!r} but the headless build was asked for")
    sift = cv2.SIFT_create()
    img = (np.random.default_rng(0).random((64, 64)) * 255).astype(np.uint8)
    sift.detectAndCompute(img, None)
    rng = np.random.default_rng(0)
    x = rng.random((50, 2)) * 100
    cv2.findFundamentalMat(x, x + 1, cv2.USAC_MAGSAC, 0.25, 0.999, 1000)
    print(f"opencv {cv2.__version__} at {cv2.__file__}; ui={ui!r}; contrib={'xfeatures2d' in dir(cv2)}")
    for p in problems:
        print("check_env: " + p, file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
