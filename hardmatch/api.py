"""Python API: ``hardmatch.evaluate(matcher, data=..., split=...)``."""
from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any, Mapping

from .geometry import EstimatorCfg
from .runner import RunCfg, evaluate_run


def default_data_root() -> Path:
    """The embedded default dataset (built on first use, no download)."""
    from .embedded import ensure_embedded

    return ensure_embedded()


def evaluate(matcher: Any, data: str | Path | None = None, split: str = "test", *,
             out: str | Path | None = None, name: str | None = None,
             config: Mapping[str, Any] | None = None, workers: int = 1,
             estimator: EstimatorCfg = EstimatorCfg(), seeds: int = 0,
             protocol: str = "fundamental", progress: bool = False, device: str = "cpu") -> dict:
    """Evaluate a matcher under the official HardMatch protocol and return ``results.json``.

    Args:
        matcher: a registry method name (``"sift"``), one of our :class:`~hardmatch.matcher.Matcher`
            adapters, or any object of the official ``BenchmarkMatcher`` protocol (``offset``,
            ``match(path_A, path_B) -> (kpts_A, kpts_B)``), used unchanged.
        data: dataset root in the official layout; None = the embedded default dataset.
        split: ``val``, ``test`` or ``all``.
        out: runs folder for the cache (None: a temporary folder, nothing kept).
        name, config: the method's name and config for the cache key (objects only; defaults:
            the class name and the object's ``cfg`` attribute if any).
        workers: scoring processes.
        estimator, seeds, protocol: see :class:`hardmatch.runner.RunCfg`.
    Returns:
        The results dict (schema ``hardmatch.results/1``).
    """
    root = Path(data) if data is not None else default_data_root()
    family = ""
    if isinstance(matcher, str):
        from .registry import build_matcher, get_spec

        spec = get_spec(matcher)
        cfg_resolved = spec.with_config(dict(config or {}))
        method_name, family = spec.name, spec.family
        factory = lambda: build_matcher(spec.name, device=device, overrides=dict(config or {}))  # noqa: E731
    else:
        method_name = name or getattr(matcher, "name", None) or type(matcher).__name__
        raw = config if config is not None else (getattr(matcher, "cfg", None) or {})
        # A matcher's cfg may be a dataclass (LoMa's Cfg): key the cache by its repr then.
        cfg_resolved = dict(raw) if isinstance(raw, Mapping) else {"cfg": repr(raw)}
        factory = lambda: matcher  # noqa: E731
    def _run(out_dir: Path) -> dict:
        cfg = RunCfg(method=str(method_name), method_cfg=cfg_resolved, family=family, split=split,
                     out=out_dir, workers=workers, estimator=estimator, seeds=seeds,
                     protocol=protocol, progress=progress, device=device)  # type: ignore[arg-type]
        return evaluate_run(cfg, root, matcher_factory=factory)

    if out is None:
        with tempfile.TemporaryDirectory(prefix="hardmatch-run-") as tmp:
            return _run(Path(tmp))
    return _run(Path(out))
