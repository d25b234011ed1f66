"""``hardmatch leaderboard RUN... -o DIR``: tables, figures and a static page from result files.

Writes ``DIR/leaderboard.md``, ``DIR/leaderboard.csv``, ``DIR/plots/*.png|svg`` and
``DIR/index.html``. Runs of different datasets, splits or protocols are refused unless
``--separate`` asks for one table per setting.
"""
from __future__ import annotations

import argparse
import logging
from pathlib import Path

from ..atomic import atomic_write_text
from ..errors import ConfigError, RunError
from . import stats
from .runs import Run, expand_run_args, explain_incompatible, group_compatible, load_run
from .tables import Board, build_board, leaderboard_csv, leaderboard_markdown

log = logging.getLogger(__name__)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("runs", nargs="+", metavar="RUN",
                   help="run folders (runs/<method>/<run_id>/), their results.json, or folders holding runs")
    p.add_argument("-o", "--out", required=True, type=Path, help="output folder (created)")
    p.add_argument("--separate", action="store_true",
                   help="runs of different datasets/splits/protocols get separate tables instead of an error")
    p.add_argument("--no-reference", action="store_true", help="leave out the rows reported in the paper")
    p.add_argument("--no-plots", action="store_true", help="tables and page only")
    p.add_argument("--level", type=float, default=0.95, help="confidence level of the intervals (default 0.95)")
    p.add_argument("--alpha", type=float, default=0.05,
                   help="significance level of the paired tests between adjacent rows (default 0.05)")
    p.add_argument("--resamples", type=int, default=stats.N_RESAMPLES,
                   help=f"bootstrap / permutation resamples (default {stats.N_RESAMPLES})")
    p.add_argument("--seed", type=int, default=stats.SEED, help="seed of the resampling (default 0)")


def load_runs(args_runs: list[str]) -> list[Run]:
    paths = expand_run_args(args_runs)
    runs = [load_run(p) for p in paths]
    seen: dict[Path, int] = {}
    for r in runs:
        seen[r.dir] = seen.get(r.dir, 0) + 1
    dup = [str(d) for d, n in seen.items() if n > 1]
    if dup:
        raise RunError(f"the same run is given more than once: {', '.join(dup)}")
    return runs


def build_boards(runs: list[Run], *, separate: bool, level: float, alpha: float, resamples: int,
                 seed: int, reference: bool) -> list[Board]:
    sets = group_compatible(runs)
    if len(sets) > 1 and not separate:
        a, b = sets[0][0], sets[1][0]
        raise RunError(
            f"the runs do not share one dataset, split and protocol, so one table would compare unlike "
            f"things: {a.results_path} and {b.results_path} differ in {explain_incompatible(a, b)}. "
            "Give runs of one setting, or pass --separate for one table per setting.")
    return [build_board(s, level=level, alpha=alpha, n_resamples=resamples, seed=seed, reference=reference)
            for s in sets]


def write_leaderboard(boards: list[Board], out: Path, sources: list[str], *, plots: bool = True) -> dict:
    """Write every output file; returns a dict of what was written (for logs and tests)."""
    from .html import leaderboard_page

    out.mkdir(parents=True, exist_ok=True)
    written = {"md": atomic_write_text(out / "leaderboard.md", leaderboard_markdown(boards)),
               "csv": atomic_write_text(out / "leaderboard.csv", leaderboard_csv(boards))}
    plot_dirs = ["plots" if len(boards) == 1 else f"plots/setting-{i + 1}" for i in range(len(boards))]
    if plots:
        from .plots import plot_all

        written["plots"] = [p for b, d in zip(boards, plot_dirs) for ps in plot_all(b, out / d).values() for p in ps]
    written["html"] = atomic_write_text(out / "index.html", leaderboard_page(boards, plot_dirs, sources))
    return written


def run(args: argparse.Namespace) -> int:
    if not 0 < args.level < 1 or not 0 < args.alpha < 1:
        raise ConfigError("--level and --alpha must lie strictly between 0 and 1")
    if args.resamples < 100:
        raise ConfigError(f"--resamples {args.resamples} is too few for stable intervals (use at least 100)")
    runs = load_runs(args.runs)
    boards = build_boards(runs, separate=args.separate, level=args.level, alpha=args.alpha,
                          resamples=args.resamples, seed=args.seed, reference=not args.no_reference)
    written = write_leaderboard(boards, args.out, [str(r.results_path) for r in runs], plots=not args.no_plots)
    for b in boards:
        for r in b.rows:
            iv = r.metrics[b.main]
            print(f"{r.rank:>3}  {r.label:<32} {b.main} {100 * iv.value:5.1f}  [{100 * iv.lo:.1f}, {100 * iv.hi:.1f}]")
    log.info("wrote %s (%d files)", args.out, 3 + len(written.get("plots", [])))
    print(f"leaderboard written to {args.out / 'index.html'}")
    return 0
