"""Benchmark: evaluation overhead per pair against the matcher's own time, for `sift`, on
../shared/data/adelaidermf (22 real pairs). Writes benchmarks/results/core_overhead.json.

overhead per pair = (wall time of the evaluation - total matcher time) / pairs, measured inside
the run (`results.json` timing), so process start-up is excluded; scoring runs in 2 workers
while the matcher runs, so part of it overlaps the matcher."""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--shared", type=Path, default=REPO.parent / "shared")
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "PYTHONPATH": str(REPO)}
        subprocess.run([sys.executable, "-m", "hardmatch", "eval", "--method", "sift", "--data",
                        str(a.shared / "data" / "adelaidermf"), "--split", "all", "--out", tmp,
                        "--workers", str(a.workers), "--no-progress"], env=env, check=True, capture_output=True)
        r = json.loads(next(Path(tmp).rglob("results.json")).read_text())
    t, n = r["timing"], r["counts"]["pairs_scored"]
    out = {
        "benchmark": "core_overhead", "method": "sift", "pairs": n, "workers": a.workers,
        "cores": os.cpu_count(), "opencv": r["versions"]["opencv"],
        "matcher_s_per_pair_mean": t["match_s_total"] / n,
        "matcher_s_per_pair_median": t["match_s_median"],
        "score_s_per_pair_mean": t["score_s_total"] / n,
        "wall_s": t["wall_s"],
        "overhead_s_per_pair": (t["wall_s"] - t["match_s_total"]) / n,
        "overhead_fraction_of_matcher": (t["wall_s"] - t["match_s_total"]) / t["match_s_total"],
        "mAA@10px": r["metrics"]["mAA@10px"],
    }
    (REPO / "benchmarks" / "results" / "core_overhead.json").write_text(json.dumps(out, indent=2) + "\n")
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
