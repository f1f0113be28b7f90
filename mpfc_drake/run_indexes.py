"""The ``--only`` option of both campaigns (``mpfc-drake campaign``, ``mpfc-drake safety
campaign``): the run indexes to re-run, of the ``--runs`` drawn, written either way, as
``--only 112,149`` or as ``--only 112 149`` (or mixed)."""

from __future__ import annotations

import argparse
import re

ONLY_METAVAR = "K[,K...]"


def add_only_argument(parser: argparse.ArgumentParser, help_text: str) -> None:
    """``--only K[,K...] [K ...]``: one or more arguments, each one index or a comma list."""
    parser.add_argument("--only", nargs="+", default=None, metavar=ONLY_METAVAR,
                        help=f"{help_text}; K,K or K K (e.g. --only 112,149 or --only 112 149)")


def parse_run_indexes(values: list[str] | None, runs: int) -> list[int] | None:
    """The sorted distinct run indexes of ``--only`` (None: not given). Raises ValueError,
    one line naming --only, for anything but whole numbers in [0, runs - 1]."""
    if values is None:
        return None
    text = " ".join(values)
    tokens = [t for t in re.split(r"[,\s]+", text.strip()) if t]
    try:
        indexes = sorted({int(t) for t in tokens})
    except ValueError:
        indexes = []
    if not indexes or not all(0 <= k < runs for k in indexes):
        raise ValueError(f"--only: must be run indexes K[,K...] or K [K ...] in [0, "
                         f"{runs - 1}] (the draws depend on --runs), got {text!r}")
    return indexes
