"""Run one scenario through the cupball graph and record it.

    python -m cupball_bringup.run --internal-model full --block 3 --runs 10 --seed 0 --out runs/NAME
        [--single-process] [--controller ofc|replay|module:Class] [--replay RECORDING]
        [--config FILE] [--step-timeout 5]

Exit status 0 when the run completed and was recorded; 1 when a node died or a step timed
out (the partial recording is kept); 2 on bad arguments or an existing output folder.
"""
from __future__ import annotations

import argparse
import sys

from cupball_plant.model import INTERNAL_MODELS

from .launch import GraphError, run_graph


def progress_bar(k: int, n: int) -> None:
    width = 30
    done = int(width * k / n)
    print(f"\r  step {k:>4}/{n} [{'#' * done}{'.' * (width - done)}]", end="" if k < n else "\n",
          file=sys.stderr, flush=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m cupball_bringup.run", description=__doc__.split("\n\n")[0])
    ap.add_argument("--internal-model", choices=INTERNAL_MODELS, default="full")
    ap.add_argument("--block", type=int, choices=(3, 4), default=3)
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", required=True, help="new bag directory to write")
    ap.add_argument("--single-process", action="store_true", help="all nodes in one process")
    ap.add_argument("--controller", default="ofc", help="ofc, replay or module:Class")
    ap.add_argument("--replay", help="recording whose commands the replay controller plays back")
    ap.add_argument("--config", help="ROS parameter YAML (default: the shipped cupball.yaml)")
    ap.add_argument("--step-timeout", type=float, default=5.0, help="seconds a step may take")
    args = ap.parse_args(argv)
    extra = {"replay.recording": args.replay} if args.replay else {}
    if args.controller == "replay" and not args.replay:
        ap.error("--controller replay needs --replay RECORDING")
    try:
        result = run_graph(args.out, args.internal_model, args.block, args.runs, args.seed, args.config,
                           args.controller, args.single_process, args.step_timeout, extra,
                           progress=progress_bar)
    except (ValueError, FileExistsError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except GraphError as exc:
        print(f"\nerror: {exc}", file=sys.stderr)
        return 1
    print(f"recorded {result.runs} runs x {result.n_steps} steps in {result.seconds:.2f} s -> {result.bag_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
