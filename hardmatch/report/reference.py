"""Numbers reported elsewhere (the LoMa paper, the official README), never measured here.

Source: ``docs/CONVENTIONS.md`` of the shared material, which quotes the LoMa paper (ECCV 2026)
Table 3 (HardMatch mAA@10px, paper data, 4096 keypoints), the paper's correspondence-protocol
table (PCK at 5/10/15/20 px) and the official ``hardmatch`` README (released data). Values are
fractions (0.481 = 48.1 %).
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Reported:
    """One reported row: a method, its metric values (fractions) and where they come from."""

    method: str
    metrics: dict[str, float]
    source: str
    data: str


_TABLE3 = "LoMa paper, Table 3"
_PAPER_DATA = "HardMatch test, paper data"
_TABLE3_ROWS = (
    ("MASt3R", 33.6), ("VGGT", 28.4), ("LoFTR", 33.1), ("RoMa", 48.1), ("UFM", 33.9),
    ("RoMa v2", 46.5), ("DISK", 22.0), ("ALIKED", 26.6), ("DeDoDe-G", 30.3),
    ("LoMa descriptor", 39.5), ("SP+SG", 36.0), ("SP+LG", 34.8), ("DISK+LG", 30.3),
    ("ALIKED+LG", 35.7), ("LoMa-B128", 48.2), ("LoMa-B", 51.1), ("LoMa-L", 53.5), ("LoMa-G", 54.3),
)

FUNDAMENTAL: tuple[Reported, ...] = tuple(
    Reported(name, {"mAA@10px": v / 100.0}, _TABLE3, _PAPER_DATA) for name, v in _TABLE3_ROWS
) + (
    Reported("LoMa (default preset)", {"mAA@10px": 0.5061}, "official hardmatch README",
             "HardMatch test, released data"),
)

_CORR = (
    ("RoMa", (52.9, 60.9, 64.1, 66.0)), ("RoMa v2", (53.2, 64.5, 70.4, 73.3)),
    ("SP+LG", (39.3, 45.1, 47.8, 49.5)), ("LoMa-G", (68.0, 74.0, 76.8, 78.2)),
)
CORRESPONDENCE: tuple[Reported, ...] = tuple(
    Reported(name, {f"pck@{t}px": v / 100.0 for t, v in zip((5, 10, 15, 20), vals)},
             "LoMa paper, appendix (correspondence protocol)", _PAPER_DATA)
    for name, vals in _CORR
)


def reported_rows(protocol: str) -> tuple[Reported, ...]:
    """The reported rows that use the metrics of ``protocol`` (sorted best first by the main metric)."""
    rows = FUNDAMENTAL if protocol == "fundamental" else CORRESPONDENCE if protocol == "correspondence" else ()
    key = "mAA@10px" if protocol == "fundamental" else "pck@10px"
    return tuple(sorted(rows, key=lambda r: -r.metrics[key]))
