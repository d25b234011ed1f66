"""``hardmatch human-baseline``: the pixel-error distribution of verify sessions.

Each verify trial (``<annotations>/verify/<annotator>.jsonl``) is one human "match": a GT point
of A shown, a click in B. Its error is the distance from the click to the GT point of B. The
PCK curve of these errors (fraction <= t px, t = 0..19 as the official protocol) is the
paper's human baseline; it is drawn beside the PCK curves of any ``results.json`` given.

Errors are in pixels of the original B, or, with ``--dataset``, of ``B_lr.jpg`` (the images the
official protocol scores in), scaling each error vector by (W_lr / W, H_lr / H).
"""
from __future__ import annotations

import argparse
import csv
import io
import json
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from hardmatch.annotations import VerifyTrial, load_verify
from hardmatch.atomic import atomic_write_bytes, atomic_write_json, atomic_write_text
from hardmatch.dataset import image_size
from hardmatch.errors import ConfigError, DatasetError

log = logging.getLogger(__name__)

THRESHOLDS_PX = tuple(range(20))  # as the official PCK curve
TABLE_PCK = (1, 3, 5, 10)


@dataclass(frozen=True)
class Summary:
    """Statistics of one set of trials (errors in pixels, times in seconds)."""

    name: str
    n: int
    median_px: float
    mean_px: float
    p90_px: float
    pck: dict[int, float]
    median_time_s: float
    median_zoom: float

    def row(self) -> dict:
        return {"annotator": self.name, "trials": self.n, "median_px": self.median_px, "mean_px": self.mean_px,
                "p90_px": self.p90_px, **{f"pck@{t}px": self.pck[t] for t in TABLE_PCK},
                "median_time_s": self.median_time_s, "median_zoom": self.median_zoom}


def pck_curve(errors: np.ndarray, thresholds: Sequence[float] = THRESHOLDS_PX) -> np.ndarray:
    """Fraction of errors <= t for each threshold (``<=``, as the official protocol)."""
    e = np.asarray(errors, dtype=np.float64)
    if e.size == 0:
        return np.zeros(len(thresholds))
    return np.array([(e <= t).mean() for t in thresholds])


def errors_lr(trials: Sequence[VerifyTrial], dataset: Path) -> np.ndarray:
    """Errors in pixels of each pair's ``B_lr.jpg`` (pair folder ``<dataset>/<pair_id>``)."""
    out = np.empty(len(trials))
    scale: dict[str, np.ndarray] = {}
    for k, t in enumerate(trials):
        if t.pair_id not in scale:
            d = dataset / t.pair_id
            if not (d / "B_lr.jpg").is_file() or not (d / "B.jpg").is_file():
                raise DatasetError(f"pair {t.pair_id!r} needs B.jpg and B_lr.jpg here", d)
            W, H = image_size(d / "B.jpg")
            Wl, Hl = image_size(d / "B_lr.jpg")
            scale[t.pair_id] = np.array([Wl / W, Hl / H])
        out[k] = float(np.hypot(*((np.subtract(t.click_B, t.gt_B)) * scale[t.pair_id])))
    return out


def summarize(name: str, errors: np.ndarray, times: np.ndarray, zooms: np.ndarray) -> Summary:
    curve = pck_curve(errors, TABLE_PCK)
    return Summary(name=name, n=int(errors.size), median_px=float(np.median(errors)), mean_px=float(errors.mean()),
                   p90_px=float(np.percentile(errors, 90)), pck=dict(zip(TABLE_PCK, map(float, curve))),
                   median_time_s=float(np.median(times)), median_zoom=float(np.median(zooms)))


def format_table(rows: Sequence[Summary]) -> str:
    head = ["annotator", "trials", "median px", "mean px", "p90 px"] + [f"pck@{t}px" for t in TABLE_PCK] + \
           ["median s", "zoom"]
    body = [[s.name, str(s.n), f"{s.median_px:.2f}", f"{s.mean_px:.2f}", f"{s.p90_px:.2f}"]
            + [f"{s.pck[t]:.3f}" for t in TABLE_PCK] + [f"{s.median_time_s:.1f}", f"{s.median_zoom:.2f}"] for s in rows]
    widths = [max(len(r[i]) for r in [head] + body) for i in range(len(head))]
    fmt = lambda r: "  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(r, widths)))
    return "\n".join([fmt(head), fmt(["-" * w for w in widths])] + [fmt(r) for r in body]) + "\n"


def plot_curves(human: dict[str, np.ndarray], methods: dict[str, np.ndarray], unit: str) -> bytes:
    """PNG bytes: human PCK curves (solid) and method PCK curves from results files (dashed)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 4.2), dpi=120)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    for name, curve in human.items():
        ax.plot(THRESHOLDS_PX, curve, "-o", ms=3, lw=2, label=f"human: {name}")
    for name, curve in methods.items():
        ax.plot(THRESHOLDS_PX, curve, "--", lw=1.5, label=name)
    ax.set_xlabel(f"threshold ({unit})")
    ax.set_ylabel("PCK")
    ax.set_ylim(0, 1.0)
    ax.set_xlim(0, THRESHOLDS_PX[-1])
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title("HardMatch: human baseline (verify clicks) vs. PCK")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def read_results_curve(path: Path) -> tuple[str, np.ndarray]:
    """(display name, 20-value pck_curve) of a ``results.json`` (docs/results-schema.md)."""
    try:
        obj = json.loads(Path(path).read_text(encoding="utf-8"))
        curve = np.asarray(obj["metrics"]["pck_curve"], dtype=np.float64)
        method = obj.get("method", {})
        name = method.get("display_name") or method.get("name") or Path(path).parent.name
    except FileNotFoundError:
        raise DatasetError("results file is missing", path) from None
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise DatasetError(f"not a results.json with metrics.pck_curve ({e})", path) from None
    if curve.shape != (len(THRESHOLDS_PX),):
        raise DatasetError(f"pck_curve has {curve.size} values, expected {len(THRESHOLDS_PX)}", path)
    return str(name), curve


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--annotations", type=Path, required=True, help="annotations folder with verify/*.jsonl")
    parser.add_argument("--annotator", action="append", help="only these annotators (repeatable)")
    parser.add_argument("--dataset", type=Path, help="dataset root: report errors in B_lr.jpg pixels")
    parser.add_argument("--results", type=Path, nargs="*", default=[], help="results.json files to draw beside")
    parser.add_argument("--out", type=Path, help="folder for human_baseline.png, .csv and .json")


def run(args) -> int:
    trials = load_verify(args.annotations)
    if args.annotator:
        trials = [t for t in trials if t.annotator in set(args.annotator)]
    if not trials:
        raise ConfigError(f"no verify trials in {args.annotations / 'verify'}"
                          + (f" for {', '.join(args.annotator)}" if args.annotator else ""))
    errors = errors_lr(trials, args.dataset) if args.dataset else np.array([t.error_px for t in trials])
    unit = "px of B_lr" if args.dataset else "px of B (original)"
    times = np.array([t.time_s for t in trials])
    zooms = np.array([t.zoom for t in trials])
    names = np.array([t.annotator for t in trials])
    rows = [summarize(a, errors[names == a], times[names == a], zooms[names == a]) for a in sorted(set(names))]
    if len(rows) > 1:
        rows.append(summarize("all", errors, times, zooms))
    table = format_table(rows)
    print(f"human baseline: {len(trials)} verify trials, errors in {unit}")
    print(table, end="")
    if args.out:
        human = {"all" if len(rows) > 1 else rows[0].name: pck_curve(errors)}
        methods = dict(read_results_curve(p) for p in args.results)
        out = Path(args.out)
        atomic_write_bytes(out / "human_baseline.png", plot_curves(human, methods, unit))
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=list(rows[0].row()))
        w.writeheader()
        for s in rows:
            w.writerow(s.row())
        atomic_write_text(out / "human_baseline.csv", buf.getvalue())
        atomic_write_json(out / "human_baseline.json", {
            "schema": "hardmatch.human-baseline/1", "unit": unit, "thresholds_px": list(THRESHOLDS_PX),
            "pck_curve": [float(v) for v in pck_curve(errors)], "table": [s.row() for s in rows],
            "methods": {k: [float(x) for x in v] for k, v in methods.items()},
        })
        for name in ("human_baseline.png", "human_baseline.csv", "human_baseline.json"):
            print(out / name)
    return 0
