"""``hardmatch compare RUN_A RUN_B``: per-pair and per-group differences, and where each wins most."""
from __future__ import annotations

import argparse
import csv
import io
import json
from pathlib import Path

from ..atomic import atomic_write_json, atomic_write_text
from ..errors import ConfigError
from . import stats
from .compare import compare_runs, comparison_rows, format_comparison
from .runs import load_run
from .tables import unique_labels


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run_a", metavar="RUN_A", help="run folder or results.json of method A")
    p.add_argument("run_b", metavar="RUN_B", help="run folder or results.json of method B")
    p.add_argument("--top", type=int, default=5, help="pairs listed where each method wins most (default 5)")
    p.add_argument("--csv", type=Path, default=None, help="also write the per-pair differences to this CSV")
    p.add_argument("--json", type=Path, default=None, help="also write the whole comparison as JSON")
    p.add_argument("--alpha", type=float, default=0.05, help="significance level (default 0.05)")
    p.add_argument("--resamples", type=int, default=stats.N_RESAMPLES, help="bootstrap / permutation resamples")
    p.add_argument("--seed", type=int, default=stats.SEED, help="seed of the resampling (default 0)")


def run(args: argparse.Namespace) -> int:
    if args.top < 0:
        raise ConfigError("--top must be >= 0")
    if not 0 < args.alpha < 1:
        raise ConfigError("--alpha must lie strictly between 0 and 1")
    a, b = load_run(args.run_a), load_run(args.run_b)
    la, lb = unique_labels([a, b]) if a.dir != b.dir else (a.display_name, b.display_name)
    c = compare_runs(a, b, label_a=la, label_b=lb, n_resamples=args.resamples, seed=args.seed)
    print(format_comparison(c, top=args.top, alpha=args.alpha))
    rows = comparison_rows(c)
    if args.csv is not None:
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
        atomic_write_text(args.csv, buf.getvalue())
    if args.json is not None:
        def sub(s):
            return {"name": s.name, "pairs": s.n, "A": s.a, "B": s.b, "A-B": s.test.mean_diff,
                    "interval": [s.test.ci.lo, s.test.ci.hi], "p_value": s.test.p_value,
                    "significant": s.test.significant(args.alpha)}

        atomic_write_json(args.json, {
            "metric": c.metric, "A": {"label": la, "results": str(a.results_path)},
            "B": {"label": lb, "results": str(b.results_path)}, "overall": sub(c.overall),
            "groups": [sub(g) for g in c.groups], "pairs": rows,
            "wins_A": [p.pair for p in c.wins("a", args.top)], "wins_B": [p.pair for p in c.wins("b", args.top)],
            "only_A": list(c.only_a), "only_B": list(c.only_b)})
    return 0
