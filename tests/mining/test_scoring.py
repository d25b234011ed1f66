"""Images (EXIF orientation), scorers, the scoring cache and the window."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from PIL import Image, ImageOps

from hardmatch.errors import ConfigError, RunError, WeightsError
from hardmatch.mining.candidates import Candidate, read_candidates, write_candidates
from hardmatch.mining.images import lr_size, orient_points, oriented_size
from hardmatch.mining.score import score_candidates
from hardmatch.mining.scorers import ScorerConfig, default_window, map_statistic, match_statistic
from hardmatch.mining.window import apply_window
from .mining_fixtures import run_cli


@settings(max_examples=30, deadline=None)
@given(o=st.integers(1, 8), w=st.integers(2, 9), h=st.integers(2, 9), data=st.data())
def test_orient_points_follows_pil_exif_transpose(o, w, h, data):
    i, j = data.draw(st.integers(0, h - 1)), data.draw(st.integers(0, w - 1))
    a = np.zeros((h, w), np.uint8)
    a[i, j] = 255
    im = Image.fromarray(a)
    exif = Image.Exif()
    exif[0x0112] = o
    im.info["exif"] = exif.tobytes()
    im.getexif()[0x0112] = o
    out = np.asarray(ImageOps.exif_transpose(im))
    assert out.shape[::-1] == oriented_size((w, h), o)
    (ii,), (jj,) = np.nonzero(out)
    x, y = orient_points(np.array([[j + 0.5, i + 0.5]]), (w, h), o)[0]
    assert (x, y) == (jj + 0.5, ii + 0.5)


@pytest.mark.parametrize("size,out", [((2000, 1500), (1024, 768)), ((1500, 2000), (768, 1024)), ((800, 600), (800, 600)),
                                      ((1025, 3), (1024, 3))])
def test_lr_size(size, out):
    assert lr_size(size) == out


def test_statistics():
    assert map_statistic(np.array([[0.1, np.nan], [0.7, 0.2]]), "max") == pytest.approx(0.7)
    assert map_statistic(np.linspace(0, 1, 101), "quantile", 0.5) == pytest.approx(0.5)
    cfg = ScorerConfig(scorer="matches", method="x", stat="score_quantile", quantile=0.5)
    assert match_statistic(np.zeros((3, 2)), np.zeros((3, 2)), np.array([0.1, 0.2, 0.9]), cfg) == pytest.approx(0.2)
    with pytest.raises(ConfigError, match="returns no match confidences"):
        match_statistic(np.zeros((3, 2)), np.zeros((3, 2)), None, cfg)
    # too few matches for F: zero inliers
    cfg_in = ScorerConfig(scorer="matches", method="x", stat="inliers")
    assert match_statistic(np.zeros((5, 2)), np.zeros((5, 2)), None, cfg_in) == 0.0


def test_inlier_statistic_on_exact_matches():
    rng = np.random.default_rng(0)
    X = np.c_[rng.uniform(-1, 1, (200, 2)), rng.uniform(4, 8, 200)]
    kA = X[:, :2] / X[:, 2:] * 500 + 400
    Xb = X + [0.5, 0.1, 0.2]
    kB = Xb[:, :2] / Xb[:, 2:] * 500 + 400
    kB[150:] = rng.uniform(0, 800, (50, 2))  # 25 % outliers
    ratio = match_statistic(kA, kB, None, ScorerConfig(scorer="matches", method="x", stat="inlier_ratio"))
    assert 0.74 <= ratio <= 0.8


def test_scorer_config_errors_and_labels():
    with pytest.raises(ConfigError, match="unknown scorer 'nope'"):
        ScorerConfig(scorer="nope", method="x", stat="max")
    with pytest.raises(ConfigError, match="has no statistic 'inliers'"):
        ScorerConfig(scorer="romav2", method="romav2", stat="inliers")
    with pytest.raises(ConfigError, match="--quantile"):
        ScorerConfig(scorer="romav2", method="romav2", stat="quantile", quantile=2)
    assert ScorerConfig(scorer="romav2", method="romav2", stat="quantile", quantile=0.95).label == "romav2:romav2:q0.95"
    assert default_window("romav2:romav2:max") == (0.3, 0.9)
    assert default_window("matches:sift:inliers") == (20.0, 100.0)
    assert default_window("matches:aliked-lg:inliers") is None and default_window("romav2:romav2:q0.9") is None


class _FakeCertainty:
    """Stands in for the RoMa v2 adapter: a certainty map that depends on the two files."""

    def __init__(self):
        self.calls = 0

    def certainty(self, a, b):
        self.calls += 1
        v = (Path(a).stat().st_size % 97) / 100
        return np.full((4, 6), v)


def _cands(tmp: Path, n: int, *, broken: int | None = None) -> tuple[list[Candidate], Path]:
    rng = np.random.default_rng(1)
    refs = []
    for i in range(n + 1):
        f = tmp / f"{i}.png"
        Image.fromarray((rng.random((20 + i, 30, 3)) * 255).astype(np.uint8)).save(f)
        if i == broken:
            f.write_bytes(b"garbage")
        refs.append({"title": f"File:{i}", "pageid": i, "sha1": f"{i:040x}", "local_path": f.name})
    cands = [Candidate(f"c/{i}", "c", "viewpoint", refs[i], refs[i + 1], "m.jsonl") for i in range(n)]
    return cands, tmp


def test_romav2_wiring_statistic_and_cache(tmp_path, monkeypatch):
    fake = _FakeCertainty()
    monkeypatch.setattr("hardmatch.mining.scorers.build_method", lambda cfg, device: fake)
    cands, d = _cands(tmp_path, 4)
    cfg = ScorerConfig(scorer="romav2", method="romav2", stat="max", image_size=64)
    out, summ = score_candidates(cands, cfg, manifest_dir=d, cache_dir=tmp_path / "cache", progress=False)
    assert summ.n_scored == 4 and fake.calls == 4
    assert all(c.scorer == "romav2:romav2:max" and 0 <= c.score < 1 for c in out)
    out2, summ2 = score_candidates(cands, cfg, manifest_dir=d, cache_dir=tmp_path / "cache", progress=False)
    assert summ2.n_cached == 4 and fake.calls == 4 and out2 == out
    # another config is another cache folder; a tampered config.json is refused
    (next((tmp_path / "cache").glob("romav2-*")) / "config.json").write_text('{"scorer": "other"}')
    with pytest.raises(RunError, match="another scorer config"):
        score_candidates(cands, cfg, manifest_dir=d, cache_dir=tmp_path / "cache", progress=False)


def test_romav2_missing_weights_stops_the_run(tmp_path, monkeypatch):
    monkeypatch.setenv("TORCH_HOME", str(tmp_path / "empty-torch-home"))  # the real weight lookup finds nothing
    cands, d = _cands(tmp_path, 2)
    cfg = ScorerConfig(scorer="romav2", method="romav2", stat="max", image_size=64)
    with pytest.raises(WeightsError, match="romav2.0.1.pt"):
        score_candidates(cands, cfg, manifest_dir=d, cache_dir=tmp_path / "cache", progress=False)
    assert not (next((tmp_path / "cache").glob("romav2-*")) / "scores.jsonl").exists()  # nothing recorded


def test_romav2_needs_a_certainty_map(tmp_path, monkeypatch):
    monkeypatch.setattr("hardmatch.mining.scorers.build_method", lambda cfg, device: object())
    cands, d = _cands(tmp_path, 1)
    with pytest.raises(ConfigError, match="has no certainty"):
        score_candidates(cands, ScorerConfig(scorer="romav2", method="sift", stat="max", image_size=64),
                         manifest_dir=d, cache_dir=tmp_path / "c", progress=False)


def test_bad_image_is_recorded_and_retried_only_on_request(tmp_path, monkeypatch):
    fake = _FakeCertainty()
    monkeypatch.setattr("hardmatch.mining.scorers.build_method", lambda cfg, device: fake)
    cands, d = _cands(tmp_path, 4, broken=2)  # image 2 is in pairs 1 and 2
    cfg = ScorerConfig(scorer="romav2", method="romav2", stat="max", image_size=64)
    out, summ = score_candidates(cands, cfg, manifest_dir=d, cache_dir=tmp_path / "cache", progress=False)
    assert (summ.n_scored, summ.n_failed) == (2, 2)
    assert [c.score is None for c in out] == [False, True, True, False]
    assert "cannot decode image" in out[1].error and "2.png" in out[1].error
    _, summ2 = score_candidates(cands, cfg, manifest_dir=d, cache_dir=tmp_path / "cache", progress=False)
    assert (summ2.n_cached, summ2.n_scored, summ2.n_failed) == (4, 0, 0)
    _, summ3 = score_candidates(cands, cfg, manifest_dir=d, cache_dir=tmp_path / "cache", progress=False,
                                retry_failed=True)
    assert (summ3.n_cached, summ3.n_failed) == (2, 2)


def test_interrupted_run_resumes(tmp_path, monkeypatch):
    class Dies(_FakeCertainty):
        def certainty(self, a, b):
            if self.calls == 2:
                raise KeyboardInterrupt
            return super().certainty(a, b)

    monkeypatch.setattr("hardmatch.mining.scorers.build_method", lambda cfg, device: Dies())
    cands, d = _cands(tmp_path, 5)
    cfg = ScorerConfig(scorer="romav2", method="romav2", stat="max", image_size=64)
    with pytest.raises(KeyboardInterrupt):
        score_candidates(cands, cfg, manifest_dir=d, cache_dir=tmp_path / "cache", progress=False)
    fake = _FakeCertainty()
    monkeypatch.setattr("hardmatch.mining.scorers.build_method", lambda cfg, device: fake)
    out, summ = score_candidates(cands, cfg, manifest_dir=d, cache_dir=tmp_path / "cache", progress=False)
    assert summ.n_cached == 2 and summ.n_scored == 3 and fake.calls == 3


def test_window_counts():
    ref = {"title": "t", "pageid": 1, "sha1": "a" * 40, "local_path": "a"}
    cs = [Candidate(f"c/{i}", "c" if i < 3 else "d", "g", ref, ref, "m").with_score(s, "x")
          for i, s in enumerate([0.1, 0.3, 0.9, 0.95, None])]
    r = apply_window(cs, 0.3, 0.9)
    assert [c.pair_id for c in r.kept] == ["c/1", "c/2"]
    assert (r.below, r.above, r.unscored) == (1, 1, 1)
    assert r.per_category == {"c": {"candidates": 3, "kept": 2}, "d": {"candidates": 2, "kept": 0}}
    with pytest.raises(ConfigError, match="--min <= --max"):
        apply_window(cs, 0.9, 0.3)


def test_cli_errors(tmp_path):
    ref = {"title": "t", "pageid": 1, "sha1": "a" * 40, "local_path": "a.png"}
    f = write_candidates(tmp_path / "c.jsonl", [Candidate("c/1", "c", "g", ref, ref, str(tmp_path / "m.jsonl"))])
    p = run_cli("pairs", "filter", str(f), cwd=tmp_path)
    assert p.returncode == 1 and "no candidate has a score" in p.stderr and "c.jsonl" in p.stderr
    write_candidates(f, [c.with_score(3.0, "matches:sift:inlier_ratio") for c in read_candidates(f)])
    p = run_cli("pairs", "filter", str(f), cwd=tmp_path)
    assert p.returncode == 2 and "give --min and --max" in p.stderr
    p = run_cli("pairs", "score", str(f), "--scorer", "matches", "--stat", "max", cwd=tmp_path)
    assert p.returncode == 2 and "has no statistic 'max'" in p.stderr
    p = run_cli("pairs", "score", str(f), "--scorer", "romav2", "--no-progress", cwd=tmp_path)
    assert p.returncode == 1 and "m.jsonl' named by the candidates is not found" in p.stderr
    (tmp_path / "m.jsonl").write_text("")
    # the paper's scorer without its weights (an empty torch hub): one clear WeightsError, no traceback
    p = run_cli("pairs", "score", str(f), "--scorer", "romav2", "--no-progress", cwd=tmp_path,
                env={"TORCH_HOME": str(tmp_path / "torch")})
    assert p.returncode == 3, p.stderr
    assert "romav2.0.1.pt" in p.stderr and "hardmatch weights fetch romav2" in p.stderr and "Traceback" not in p.stderr
    p = run_cli("pairs", "score", str(f), "--scorer", "matches", "--no-progress", cwd=tmp_path)
    assert p.returncode == 1 and "no pair could be scored (first error: c/1: " in p.stderr and "a.png: image is missing" in p.stderr
    p = run_cli("pairs", "sample", str(tmp_path / "none.jsonl"), cwd=tmp_path)
    assert p.returncode == 1 and "manifest not found" in p.stderr


def test_command_help_lists_its_options(tmp_path):
    p = run_cli("pairs", "score", "--help", cwd=tmp_path)
    assert p.returncode == 0 and "--scorer" in p.stdout and "--retry-failed" in p.stdout
    p = run_cli("build", "--help", cwd=tmp_path)
    assert p.returncode == 0 and "--annotations" in p.stdout and "--strict" in p.stdout
