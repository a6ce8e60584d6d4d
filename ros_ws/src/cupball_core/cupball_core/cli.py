"""The command-line options every cupball entry point shares: one name, one meaning, one default.

``--models``/``--blocks`` take one or more values, ``--runs`` is a number of stochastic runs,
``--recordings`` takes recording paths, ``--human`` a folder or trial files, ``--out`` a new
folder, ``--force`` allows writing into a non-empty one. Every option's help shows its default.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from .config import Config, load_config
from .model import INTERNAL_MODELS
from .outputs import prepare_output_dir


def parser(prog: str, doc: str | None) -> argparse.ArgumentParser:
    """An ArgumentParser whose description is the module docstring's first paragraph and whose
    help lists every default."""
    return argparse.ArgumentParser(prog=prog, description=(doc or "").split("\n\n")[0],
                                   formatter_class=argparse.ArgumentDefaultsHelpFormatter)


def add_config(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--config", default=None,
                    help="ROS parameter YAML overriding the shipped cupball.yaml (None: the shipped file)")


def add_scenarios(ap: argparse.ArgumentParser, runs: int = 10) -> None:
    """--models, --blocks, --runs, --seed."""
    ap.add_argument("--models", nargs="+", choices=INTERNAL_MODELS, default=list(INTERNAL_MODELS),
                    help="internal models")
    ap.add_argument("--blocks", nargs="+", type=int, default=None,
                    help="experimental blocks (None: every block of task.blocks)")
    ap.add_argument("--runs", type=int, default=runs, help="stochastic runs per scenario")
    ap.add_argument("--seed", type=seed, default=0, help="seed of the noise streams")


#: Largest seed: ROS integer parameters are int64.
MAX_SEED = 2**63 - 1


def seed(text: str) -> int:
    """argparse type of --seed: an integer in 0..2^63-1 (checked before any node starts)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected an integer in 0..{MAX_SEED}") from None
    if not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"{text}: expected an integer in 0..{MAX_SEED} (ROS int64)")
    return value


def positive_seconds(text: str) -> float:
    """argparse type of a duration in seconds: a finite positive number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a number of seconds") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text}: expected a finite positive number of seconds")
    return value


def add_output(ap: argparse.ArgumentParser, required: bool = True, default_help: str = "") -> None:
    """--out and --force."""
    ap.add_argument("--out", required=required, default=None,
                    help="new output folder" + (f" ({default_help})" if default_help else ""))
    ap.add_argument("--force", action="store_true", help="write into an existing non-empty folder")


def experiment_parser(prog: str, doc: str | None, runs: int = 10) -> argparse.ArgumentParser:
    """Parser with --config, --models, --blocks, --runs, --seed."""
    ap = parser(prog, doc)
    add_config(ap)
    add_scenarios(ap, runs)
    return ap


def config_or_exit(ap: argparse.ArgumentParser, path: str | Path | None) -> Config:
    """Load the configuration; a bad file ends the program with exit status 2, naming it."""
    try:
        return load_config(path)
    except ValueError as exc:
        ap.exit(2, f"error: {exc}\n")
    raise AssertionError("unreachable")  # pragma: no cover


def output_dir_or_none(path: str | Path, force: bool) -> Path | None:
    """``outputs.prepare_output_dir``; on a non-empty folder or a file in the way, None after
    printing the error (naming the path) to stderr: the caller then exits with status 2."""
    try:
        return prepare_output_dir(path, force)
    except (FileExistsError, NotADirectoryError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return None


def blocks_or_exit(ap: argparse.ArgumentParser, cfg: Config, blocks: list[int] | None) -> list[int]:
    """The requested blocks (default: every block of the configuration), each checked."""
    blocks = list(cfg.task.blocks) if blocks is None else blocks
    bad = [b for b in blocks if b not in cfg.task.blocks]
    if bad:
        ap.exit(2, f"error: --blocks {bad}: not in task.blocks {cfg.task.blocks}\n")
    return blocks
