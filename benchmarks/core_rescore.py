"""Benchmark: rescoring N cached pairs with `hardmatch eval --rescore` (--workers 1 and 2) beside a
serial loop like the official package's (load matches, MAGSAC, epipolar distance, PCK) on the
same cached matches. Numbers go to benchmarks/results/core_rescore.json.

Data: the 22 real AdelaideRMF pairs of ../shared/data with their golden SIFT matches, repeated
to N pair folders (files symlinked; each copy is a distinct pair of a distinct category), so the
work per pair is real. Usage: python benchmarks/core_rescore.py [--pairs 1000] [--shared ../shared]
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def build(shared: Path, n: int, root: Path, matches: Path) -> None:
    src = sorted((shared / "data" / "adelaidermf" / "adelaidermf").iterdir())
    gold = shared / "golden" / "adelaidermf_sift"
    matches.mkdir(parents=True)
    for i in range(n):
        s = src[i % len(src)]
        cat = f"rep{i // 10:03d}"
        d = root / cat / f"{s.name}_{i:04d}"
        d.mkdir(parents=True)
        for f in ("A_lr.jpg", "B_lr.jpg", "corresp.txt", "corresp_lr.txt", "categories.txt"):
            os.symlink(s / f, d / f)
        os.symlink(gold / f"adelaidermf__{s.name}.npz", matches / f"{cat}__{d.name}.npz")


def official_like_loop(root: Path, matches: Path) -> tuple[float, float]:
    """The official package's per-pair work, serially: its dataset decodes both images to RGB
    (``Image.open(...).convert("RGB")``; its 640 x 640 resize to tensors is left out here, so
    this loop is faster than the official one), reads the GT, runs MAGSAC, scores."""
    import cv2
    from PIL import Image

    from hardmatch.dataset import discover_pairs, read_corresp, official_gt_roundtrip
    from hardmatch.geometry import FALLBACK_F, symmetric_epipolar_distance

    t0 = time.perf_counter()
    curves = []
    for p in discover_pairs(root):
        a, b = Image.open(p.image_A).convert("RGB"), Image.open(p.image_B).convert("RGB")
        gt = official_gt_roundtrip(read_corresp(p.corresp_lr), a.size, b.size)
        z = np.load(matches / f"{p.category}__{p.name}.npz")
        try:
            F, _ = cv2.findFundamentalMat(z["kpts_A"], z["kpts_B"], cv2.USAC_MAGSAC, 0.25, 0.999, 100000)
        except cv2.error:
            F = None
        F = FALLBACK_F if F is None else F
        e = symmetric_epipolar_distance(gt[:, :2], gt[:, 2:], F).reshape(-1, 1)
        curves.append([(e <= t).astype(np.float32).mean() for t in range(20)])
    dt = time.perf_counter() - t0
    m = np.stack(curves, axis=1).astype(np.float64).mean(axis=1)[:11].mean()
    return dt, float(m)


def hm(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.run([sys.executable, "-m", "hardmatch", *args], env=env, capture_output=True, text=True, check=True)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--pairs", type=int, default=1000)
    ap.add_argument("--shared", type=Path, default=REPO.parent / "shared")
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="hm-bench-"))
    try:
        root, matches, out = tmp / "data", tmp / "matches", tmp / "runs"
        build(a.shared, a.pairs, root, matches)
        common = ["--method", "sift", "--data", str(root), "--split", "all", "--out", str(out), "--no-progress"]
        hm("eval", *common, "--matches", str(matches), "--workers", "2")  # fills the matches cache
        res = {}
        for w in (1, 2):
            for f in out.rglob("scores-*.jsonl"):
                f.unlink()
            t0 = time.perf_counter()
            hm("eval", *common, "--rescore", "--workers", str(w))
            res[f"hardmatch_rescore_workers{w}_s"] = time.perf_counter() - t0
            r = json.loads(next(out.rglob("results.json")).read_text())
            res[f"mAA@10px_workers{w}"] = r["metrics"]["mAA@10px"]
        loop_s, loop_maa = official_like_loop(root, matches)
        res["official_like_serial_loop_s"] = loop_s
        res["mAA@10px_official_like_loop"] = loop_maa
        res["speedup_workers2_vs_loop"] = loop_s / res["hardmatch_rescore_workers2_s"]
        res["identical_numbers"] = res["mAA@10px_workers1"] == res["mAA@10px_workers2"] == loop_maa
        import cv2

        out_json = {"benchmark": "core_rescore", "pairs": a.pairs, "cores": os.cpu_count(),
                    "cpu": platform.processor() or platform.machine(), "opencv": cv2.__version__,
                    "note": "wall times of whole CLI processes (start-up and spawn included)", **res}
        dst = REPO / "benchmarks" / "results" / "core_rescore.json"
        dst.write_text(json.dumps(out_json, indent=2) + "\n")
        print(json.dumps(out_json, indent=2))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
