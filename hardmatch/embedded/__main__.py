"""``python -m hardmatch.embedded [--rebuild] [--cache DIR] [--out DIR]``: print the root of the
embedded dataset, building it first if needed (or build a copy into ``--out``)."""
from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from ..errors import HardMatchError
from . import ensure_embedded


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m hardmatch.embedded", description=__doc__)
    p.add_argument("--cache", type=Path, help="cache folder (default $HARDMATCH_CACHE or ~/.cache/hardmatch)")
    p.add_argument("--rebuild", action="store_true", help="build anew even if a valid copy exists")
    p.add_argument("--out", type=Path, help="build a copy into this new folder instead of the cache")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr)
    try:
        if args.out is not None:
            from .build import build_embedded

            root = build_embedded(args.out)
        else:
            root = ensure_embedded(args.cache, rebuild=args.rebuild)
    except HardMatchError as e:
        print(f"hardmatch.embedded: error: {e}", file=sys.stderr)
        return e.exit_code
    print(root)
    return 0


if __name__ == "__main__":
    sys.exit(main())
