"""HardMatch: the toolkit of a very hard image-matching benchmark.

Importing the package has no side effects: no torch, no device choice, no disk, no network,
no logging set-up. ``hardmatch.evaluate`` is loaded on first use.
"""
# No `from __future__ import annotations` here: it would bind the name `annotations` in this
# package and shadow the submodule hardmatch.annotations in `from hardmatch import annotations`.

__version__ = "0.1.0"
__all__ = ["__version__", "evaluate"]


def __getattr__(name: str):
    if name == "evaluate":
        from .api import evaluate

        return evaluate
    raise AttributeError(f"module 'hardmatch' has no attribute {name!r}")
