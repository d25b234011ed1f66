"""The table of built-in methods: data only (no imports of torch or of any adapter)."""
from __future__ import annotations

from hardmatch.registry import MethodSpec

METHODS: tuple[MethodSpec, ...] = (
    MethodSpec(
        name="sift",
        family="classical",
        factory="baselines.classical:OpenCVMatcher",
        config={"detector": "sift", "max_features": 8000, "ratio": 0.8, "mutual": False},
        convention="center",
        description="OpenCV SIFT, nearest neighbour with Lowe's ratio test",
        supports_locate=False,
    ),
)
