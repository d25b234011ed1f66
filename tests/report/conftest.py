"""Fixtures of the report tests: real runs of ``hardmatch eval`` on ../shared/data (made once per
session), a hostile copy of one, and a headless Chromium."""
from __future__ import annotations

import json
import shutil
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from tests.conftest import run_cli

from .chromium import find_chromium


def _eval(data: Path, out: Path, *extra: str) -> Path:
    p = run_cli("eval", "--method", "sift", "--data", str(data), "--split", "all", "--out", str(out),
                "--no-progress", *extra, check=True)
    line = [ln for ln in p.stdout.splitlines() if ln.startswith("results: ")][-1]
    return Path(line.split("results: ", 1)[1]).parent


@pytest.fixture(scope="session")
def real_runs(adelaide_root: Path, tmp_path_factory) -> dict[str, Path]:
    """Two real runs on adelaidermf (22 pairs, split all): SIFT with 8000 and with 1000 features,
    and one scoring the golden SIFT matches under a non-official RANSAC threshold (another protocol)."""
    out = tmp_path_factory.mktemp("runs")
    golden = adelaide_root.parent.parent / "golden" / "adelaidermf_sift"
    jobs = {
        "sift": (out,),
        "sift1k": (out, "--set", "max_features=1000"),
        "sift_thr05": (tmp_path_factory.mktemp("runs_thr"), "--matches", str(golden), "--ransac-threshold", "0.5"),
    }
    # The runs are independent processes: run them side by side (the matcher uses one core).
    with ThreadPoolExecutor(max_workers=3) as pool:
        futures = {k: pool.submit(_eval, adelaide_root, *v) for k, v in jobs.items()}
        return {k: f.result() for k, f in futures.items()}


def copy_run(src: Path, dst: Path, **edits) -> Path:
    """Copy a run folder; ``edits`` set keys of ``results.json`` ("method.display_name"=...)."""
    shutil.copytree(src, dst)
    res = json.loads((dst / "results.json").read_text())
    for dotted, value in edits.items():
        obj = res
        *head, last = dotted.split("__")
        for k in head:
            obj = obj[k]
        obj[last] = value
    (dst / "results.json").write_text(json.dumps(res, indent=2))
    return dst


@pytest.fixture(scope="session")
def hostile_run(real_runs, tmp_path_factory) -> Path:
    """A real run whose results.json names its method ``<script>alert(1)</script>``, as a
    submitted result file might."""
    return copy_run(real_runs["sift1k"], tmp_path_factory.mktemp("hostile") / "run",
                    method__display_name="<script>alert(1)</script>")


@pytest.fixture(scope="session")
def leaderboard_dir(real_runs, hostile_run, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("lb")
    run_cli("leaderboard", str(real_runs["sift"]), str(real_runs["sift1k"]), str(hostile_run), "-o", str(out),
            check=True)
    return out


@pytest.fixture
def chromium():
    if find_chromium() is None:
        pytest.skip("chromium is not installed (apt-get install -y chromium)")
    pytest.importorskip("websocket")
    from .chromium import Chromium

    with Chromium() as b:
        yield b
