"""Scoring throughput (pairs/s) of each pair scorer, on real image pairs.

    HARDMATCH_SHARED=/work/shared PYTHONPATH=. python benchmarks/mining_score.py [--pairs 40] [--device cpu]

Candidates: every AdelaideRMF image of ../shared/data (44 images, 455-2272 px wide), paired at
random within the set (mostly unrelated pairs, as mining sees them) by the real sampler. Each
scorer runs through ``score_candidates`` with a fresh cache; ``pairs_per_s`` counts scorer time
only (the reduced copies are written first, in a warm-up pass that is timed separately).
Writes ``benchmarks/results/mining.json`` (merged with what is there, keyed by scorer and device).
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import tempfile
import time
from pathlib import Path

from hardmatch.errors import HardMatchError
from hardmatch.mining.manifest_reader import ManifestEntry
from hardmatch.mining.sample import SampleConfig, sample_pairs
from hardmatch.mining.score import reduced_image, score_candidates
from hardmatch.mining.scorers import ScorerConfig

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("HARDMATCH_SHARED", REPO.parent / "shared"))
RESULTS = REPO / "benchmarks" / "results" / "mining.json"

CONFIGS = {
    "matches:sift (default: 1024 px, 8000 features, inliers)":
        ScorerConfig(scorer="matches", method="sift", stat="inliers"),
    "matches:sift (512 px, 2000 features, inliers)":
        ScorerConfig(scorer="matches", method="sift", stat="inliers", image_size=512, method_config={"max_features": 2000}),
    "matches:aliked-lg (1024 px, inliers)":
        ScorerConfig(scorer="matches", method="aliked-lg", stat="inliers"),
    "matches:xfeat (1024 px, inliers)":
        ScorerConfig(scorer="matches", method="xfeat", stat="inliers"),
    "romav2 (max of certainty)": ScorerConfig(scorer="romav2", method="romav2", stat="max"),
}


def entries_from_shared() -> list[ManifestEntry]:
    out = []
    root = SHARED / "data" / "adelaidermf"
    for i, f in enumerate(sorted(root.glob("*/*/[AB].jpg"))):
        sha1 = hashlib.sha1(f.read_bytes()).hexdigest()
        out.append(ManifestEntry(category="adelaidermf", group="viewpoint", title=f"File:{f.parent.name}_{f.name}",
                                 pageid=i, sha1=sha1, local_path=f.relative_to(root).as_posix(), path=f, line=i + 1,
                                 raw={}))
    return out


def calibrate(entries: list[ManifestEntry], random_pairs, root: Path) -> dict:
    """Default proxy statistic on the true pairs (A/B of one scene) and on the random pairs."""
    import numpy as np

    from hardmatch.mining.candidates import Candidate

    by_scene: dict[str, dict[str, ManifestEntry]] = {}
    for e in entries:
        by_scene.setdefault(Path(e.local_path).parent.name, {})[Path(e.local_path).stem] = e
    true = [Candidate(f"adelaidermf/{s}", "adelaidermf", "viewpoint", d["A"].ref(), d["B"].ref(), "shared")
            for s, d in sorted(by_scene.items())]
    true_keys = {frozenset((c.A["sha1"], c.B["sha1"])) for c in true}
    cfg = ScorerConfig(scorer="matches", method="sift", stat="inliers")
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, cs in (("true_pairs", true), ("random_pairs", [c for c in random_pairs
                                                                  if frozenset((c.A["sha1"], c.B["sha1"])) not in true_keys])):
            scored, _ = score_candidates(cs, cfg, manifest_dir=root, cache_dir=Path(tmp), progress=False)
            v = np.array([c.score for c in scored if c.score is not None])
            out[name] = {"n": int(v.size), **{f"p{q}": float(np.percentile(v, q)) for q in (5, 25, 50, 75, 95)},
                         "max": float(v.max()), "min": float(v.min())}
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--pairs", type=int, default=40)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--only", default=None, help="substring of a config name")
    ap.add_argument("--calibrate", action="store_true",
                    help="also score the 22 true AdelaideRMF pairs with the default proxy and record both distributions")
    a = ap.parse_args()
    entries = entries_from_shared()
    cands, _ = sample_pairs(entries, SampleConfig(per_category=a.pairs, seed=0), manifest="shared")
    root = SHARED / "data" / "adelaidermf"
    results = json.loads(RESULTS.read_text()) if RESULTS.exists() else {}
    import cv2

    for name, cfg in CONFIGS.items():
        if a.only and a.only not in name:
            continue
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            for c in cands:
                for ref in (c.A, c.B):
                    reduced_image(root / ref["local_path"], ref["sha1"], Path(tmp), cfg.image_size)
            prep = time.perf_counter() - t0
            t0 = time.perf_counter()
            try:
                _, summ = score_candidates(cands, cfg, manifest_dir=root, cache_dir=Path(tmp), device=a.device,
                                           progress=False)
            except HardMatchError as e:
                row = {"status": "unavailable", "reason": str(e)}
            else:
                wall = time.perf_counter() - t0
                row = {"status": "ok", "pairs": summ.n_pairs, "failed": summ.n_failed,
                       "pairs_per_s": round(summ.pairs_per_s or 0.0, 3), "wall_s": round(wall, 2),
                       "image_prep_s": round(prep, 2)}
        row.update({"device": a.device, "cpu": platform.processor() or platform.machine(), "cores": os.cpu_count(),
                    "opencv": cv2.__version__, "date": time.strftime("%Y-%m-%d")})
        results[f"{name} @ {a.device}"] = row
        print(f"{name} @ {a.device}: {row}")
    if a.calibrate:
        results["calibration matches:sift:inliers"] = calibrate(entries, cands, root)
        print(results["calibration matches:sift:inliers"])
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(results, indent=2, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
