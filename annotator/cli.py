"""``hardmatch annotate triage|label|verify|export|import-wxbs``.

The GUI modes need OpenCV's GUI build and a display; ``export`` and ``import-wxbs`` are plain
file conversions. cv2 is imported only by the GUI modes.
"""
from __future__ import annotations

import argparse
import logging
from pathlib import Path

from hardmatch import annotations as an
from hardmatch.dataset import image_size
from hardmatch.errors import ConfigError, DatasetError

from . import pairs as P

log = logging.getLogger(__name__)


def _size(s: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in s.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT, got {s!r}") from None
    if w < 400 or h < 300:
        raise argparse.ArgumentTypeError(f"canvas {s} is too small (at least 400x300)")
    return w, h


def _common(p: argparse.ArgumentParser, gui: bool = True) -> None:
    p.add_argument("--annotations", type=Path, required=True, help="the annotations folder (written)")
    p.add_argument("--annotator", required=True, help="your annotator id (letters, digits, _ . -)")
    if gui:
        p.add_argument("--canvas", type=_size, default=(1600, 900), metavar="WxH",
                       help="window canvas size in screen pixels (default 1600x900)")


def _pair_args(p: argparse.ArgumentParser, *, candidates: bool) -> None:
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--pair", type=Path, nargs="+", metavar="DIR", help="official-layout pair folder(s)")
    g.add_argument("--images", type=Path, nargs=2, metavar=("A", "B"), help="two image files")
    g.add_argument("--dataset", type=Path, metavar="ROOT", help="every pair folder of a dataset")
    if candidates:
        g.add_argument("--candidates", type=Path, metavar="JSONL",
                       help="candidates.jsonl: label the pairs triaged as matchable")
    p.add_argument("--pair-id", help="pair id for --images (default local/<stemA>__<stemB>)")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="mode", metavar="MODE", required=True)
    t = sub.add_parser("triage", help="decide matchable / unmatchable / dynamic and groups, pair by pair")
    t.add_argument("--candidates", type=Path, required=True, help="candidates.jsonl (data_manifest/SCHEMAS.md 2)")
    t.add_argument("--target", type=int, default=10, help="matchable pairs wanted per category (default 10)")
    _common(t)
    lab = sub.add_parser("label", help="click correspondences (8-28 per pair)")
    _pair_args(lab, candidates=True)
    lab.add_argument("--include-dynamic", action="store_true",
                     help="with --candidates: also the pairs triaged dynamic")
    lab.add_argument("--import-wxbs", type=Path, metavar="CORRS",
                     help="start a new annotation from a WxBS corrs.txt (with --images or one --pair)")
    lab.add_argument("--wxbs-convention", choices=("corner", "center"), default="corner",
                     help="pixel convention of the --import-wxbs file (default corner)")
    _common(lab)
    v = sub.add_parser("verify", help="human baseline: find GT points of A in B")
    _pair_args(v, candidates=False)
    v.add_argument("--trials", type=int, default=5, help="points per pair (default 5)")
    v.add_argument("--seed", type=int, default=0, help="seed of the point draw (default 0)")
    _common(v)
    e = sub.add_parser("export", help="write corresp.txt (and corresp_lr.txt, corrs.txt) of an annotation")
    e.add_argument("annotation", type=Path, help="an annotation file labels/<pair_id>/<annotator>.json")
    e.add_argument("--out", type=Path, required=True, help="folder to write into")
    e.add_argument("--lr", type=Path, nargs=2, metavar=("A_LR", "B_LR"),
                   help="the reduced images: also write corresp_lr.txt in their pixels")
    e.add_argument("--wxbs", action="store_true", help="also write a WxBS corrs.txt")
    e.add_argument("--wxbs-convention", choices=("corner", "center"), default="corner")
    w = sub.add_parser("import-wxbs", help="turn a WxBS corrs.txt into an annotation file")
    w.add_argument("corrs", type=Path)
    w.add_argument("--images", type=Path, nargs=2, required=True, metavar=("A", "B"))
    w.add_argument("--pair-id", help="default local/<stemA>__<stemB>")
    w.add_argument("--wxbs-convention", choices=("corner", "center"), default="corner")
    _common(w, gui=False)


def resolve_pairs(args) -> list[P.PairSource]:
    if args.pair:
        return [P.from_folder(d) for d in args.pair]
    if args.images:
        return [P.from_images(*args.images, pair_id=args.pair_id)]
    if args.dataset:
        found = P.from_dataset(args.dataset)
        if not found:
            raise DatasetError("no pair folders with A.jpg and B.jpg", args.dataset)
        return found
    from .triage import load_candidates

    wanted = {"matchable", "dynamic"} if getattr(args, "include_dynamic", False) else {"matchable"}
    decided = an.load_triage(args.annotations)  # every annotator's triage, the latest decision wins
    chosen = [P.PairSource(c.pair_id, c.path_A, c.path_B) for c in load_candidates(args.candidates)
              if c.pair_id in decided and decided[c.pair_id].decision in wanted]
    if not chosen:
        raise DatasetError(f"no pair of this file was triaged as {' or '.join(sorted(wanted))} in "
                           f"{args.annotations / 'triage'}", args.candidates)
    return chosen


def _check_id(annotator: str) -> str:
    try:
        return an.check_annotator(annotator)
    except ValueError as e:
        raise ConfigError(str(e)) from None


def run(args) -> int:
    if getattr(args, "annotator", None) is not None:
        _check_id(args.annotator)
    if args.mode == "export":
        return _export(args)
    if args.mode == "import-wxbs":
        return _import_wxbs(args)
    from . import view  # cv2 only from here on

    view.check_gui()
    cfg = view.ViewCfg(canvas=args.canvas)
    if args.mode == "triage":
        from . import triage as T

        cands = T.load_candidates(args.candidates)
        records = an.read_triage_log(an.triage_path(args.annotations, args.annotator))
        session = T.start(cands, args.annotator, records)
        view.run_window(view.TriageScreen(session, args.annotations, cfg, target=args.target))
        return 0
    pairs = resolve_pairs(args)
    if args.mode == "label":
        imported = None
        if args.import_wxbs:
            if len(pairs) != 1:
                raise ConfigError("--import-wxbs goes with one pair")
            imported = an.read_wxbs_corrs(args.import_wxbs, convention=args.wxbs_convention)
        start = 0
        if args.candidates:  # resume at the first pair not marked done
            for k, p in enumerate(pairs):
                f = an.annotation_path(args.annotations, p.pair_id, args.annotator)
                if not (f.exists() and an.load_annotation(f).status == "done"):
                    start = k
                    break
        view.run_window(view.LabelScreen(pairs, args.annotations, args.annotator, cfg, import_points=imported,
                                         start_index=start))
        return 0
    done = {(t.pair_id, t.point_id) for t in an.read_verify_log(an.verify_path(args.annotations, args.annotator))}
    trials = view.plan_trials(pairs, args.annotator, done, per_pair=args.trials, seed=args.seed)
    if not trials:
        log.info("every point of these pairs is already done by %s", args.annotator)
        return 0
    view.run_window(view.VerifyScreen(trials, args.annotations, args.annotator, cfg))
    return 0


def _export(args) -> int:
    ann = an.load_annotation(args.annotation)
    out = Path(args.out)
    written = [an.write_corresp(out / "corresp.txt", an.export_corresp(ann, ann.image_A.size, ann.image_B.size))]
    if args.lr:
        rows = an.export_corresp(ann, image_size(args.lr[0]), image_size(args.lr[1]))
        written.append(an.write_corresp(out / "corresp_lr.txt", rows))
    if args.wxbs:
        written.append(an.write_wxbs_corrs(out / "corrs.txt", ann.points, convention=args.wxbs_convention))
    for f in written:
        print(f)
    return 0


def _import_wxbs(args) -> int:
    pair = P.from_images(*args.images, pair_id=args.pair_id)
    rows = an.read_wxbs_corrs(args.corrs, convention=args.wxbs_convention)
    target = an.annotation_path(args.annotations, pair.pair_id, args.annotator)
    if target.exists():
        raise DatasetError("an annotation exists already; not overwriting it", target)
    infos = [an.ImageInfo(str(p), *image_size(p), an.file_sha256(p)) for p in (pair.path_A, pair.path_B)]
    for side, info, col in (("A", infos[0], 0), ("B", infos[1], 2)):
        xy = rows[:, col:col + 2]
        if len(xy) and ((xy < 0).any() or (xy[:, 0] > info.width).any() or (xy[:, 1] > info.height).any()):
            raise DatasetError(f"points outside image {side} ({info.width} x {info.height})", args.corrs)
    ann = an.Annotation(pair_id=pair.pair_id, annotator=args.annotator, image_A=infos[0], image_B=infos[1],
                        points=rows, status="in_progress", updated=an.now_iso())
    an.save_annotation(target, ann)
    print(target)
    return 0
