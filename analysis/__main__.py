"""Command line of the analysis package.

    python -m analysis human FILES_OR_FOLDERS... [--json OUT]
    python -m analysis compare --recordings RECORDINGS... [--human FILES_OR_FOLDERS...] --out DIR [--force]
        [--allow-partial]

``human`` prints, per trial, the file, participant, block, onset time in the file, movement
duration, peak times, peak ratio, Bazzi et al.'s peak count/ratio and aligned length (and writes
them as JSON), then per participant and block: n trials, two-peak share under both rules,
median ratio and the trials where the rules disagree. ``compare`` writes CSV tables,
``summary.json`` (with ``population``: analysis.population.population_report by participant and
block) and Figs 3-6 plus the population Figs 3, 4 and 6 into a new folder DIR (an existing
non-empty DIR is refused unless --force); its files appear only complete (written aside and
renamed; a full disk leaves none). A bad input file is reported by name, the other
inputs are still analysed, and the exit status is 1; 0 when every input was used; 1 and no
output when no recording or no human trial is usable. An
incomplete, truncated or corrupt recording is such an error unless --allow-partial; so is a
recording whose block has no human trials among those given (naming both).
"""
from __future__ import annotations

import contextlib
import csv
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path

from cupball_core.cli import output_dir_or_none, parser
from cupball_core.outputs import write_text_atomic
from cupball_core.recording import RecordingError

from . import figures
from .human import DATA_DIR, load_trial, model_coordinates, trial_paths
from . import population_figures as pfig
from .pipeline import analyse_human, analyse_recording, compare, group_trials
from .population import peak_rules, population_report


def _print_human(rows: list[dict]) -> None:
    print(f"{'file':<42} {'part.':<5} {'blk':>3} {'onset s':>8} {'dur s':>6} {'peaks (s)':<18} {'ratio':>6} "
          f"{'Bazzi n/ratio':>13} {'len':>4}")
    for r in rows:
        peaks = ", ".join(f"{t:.2f}" for t in r["peak_times_s"])
        ratio = f"{r['peak_ratio']:.3f}" if r["peak_ratio"] is not None else "-"
        bz = f"{r['bazzi_n_peaks']}/" + (f"{r['bazzi_peak_ratio']:.3f}" if r["bazzi_peak_ratio"] is not None else "-")
        print(f"{Path(r['file']).name:<42} {r['participant']:<5} {r['block'] or '?':>3} {r['onset_s']:>8.3f} "
              f"{r['movement_duration_s']:>6.3f} {peaks:<18} {ratio:>6} {bz:>13} {r['aligned_length']:>4}")


def _print_participants(hs) -> None:
    """Per participant and block: n trials, two-peak share (ours, Bazzi's), median ratio, and the
    trials whose peak count differs between the two rules."""
    print(f"\n{'part.':<5} {'blk':>3} {'n':>3} {'two peaks':>9} {'Bazzi':>6} {'median ratio':>12}  rules differ in")
    for block, groups in group_trials(hs).items():
        rules = peak_rules({p: h.trials for p, h in groups.items()})
        for p, d in rules.items():
            med = f"{d['median_ratio']:.3f}" if d["median_ratio"] is not None else "-"
            differ = ", ".join(Path(groups[p].rows[i]["file"]).name for i in d["differ"]) or "-"
            print(f"{p:<5} {block or '?':>3} {d['n_trials']:>3} {d['two_peak_share']:>9.2f} "
                  f"{d['bazzi_two_peak_share']:>6.2f} {med:>12}  {differ}")


def cmd_human(args) -> int:
    hs = analyse_human(trial_paths(args.files))
    _print_human(hs.rows)
    if hs.rows:
        _print_participants(hs)
    for e in hs.errors:
        print(f"error: {e}", file=sys.stderr)
    if args.json:
        out = Path(args.json)
        if not out.parent.is_dir():
            print(f"error: --json {out}: the folder {out.parent} does not exist", file=sys.stderr)
            return 2
        if out.exists() and not args.force:
            print(f"error: {out} exists; pass --force to overwrite it", file=sys.stderr)
            return 2
        try:
            write_text_atomic(out, json.dumps({"trials": hs.rows, "errors": hs.errors}, indent=2))
        except OSError as exc:
            print(f"error: {exc}; nothing written", file=sys.stderr)
            return 1
    return 1 if hs.errors else 0


def write_tables(summary: dict, out: Path) -> None:
    """scenarios.csv (one row per scenario) and per_trial_rmse.csv (one row per human trial)."""
    keys = ["label", "controller", "internal_model", "block", "recording", "complete", "horizon_s", "n_runs", "two_peak_fraction", "peak_ratio_median",
            "peak_velocity_mps", "peak_velocity_time_s", "final_x_error_m", "final_phi_abs_rad",
            "residual_phi_amplitude_rad"]
    with open(out / "scenarios.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(keys)
        for s in summary["scenarios"]:
            w.writerow([s.get(k) for k in keys])
    rows = [{"block": s["block"], **r} for s in summary["scenarios"] for r in s.get("per_trial", [])]
    # one row per (recording, human trial): "recording" and "controller" name the recording
    if rows:
        with open(out / "per_trial_rmse.csv", "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)


def run_compare(run_paths, human_paths, out: Path, blocks=None,
                allow_partial: bool = False) -> tuple[dict, list[str]]:
    """Analyse recordings and human trials (of ``blocks`` only, if given), write tables,
    summary.json and figures into out."""
    errors, sims = [], []
    for p in run_paths:
        try:
            sims.append(analyse_recording(p, allow_partial=allow_partial))
        except (RecordingError, ValueError) as exc:
            errors.append(str(exc))
    hs = analyse_human(human_paths)
    errors += hs.errors
    human = {b: h for b, h in group_trials(hs, "block").items() if blocks is None or b in blocks}
    if not sims or not any(h.rows for h in human.values()):
        raise NoUsableInput("nothing to compare: " + ("no readable recording" if not sims else
                            "no usable human trial") + (f" ({'; '.join(errors)})" if errors else ""))
    summary = compare(sims, human)
    full_runs = {s.block: s.runs for s in sims if s.internal_model == "full" and s.controller in ("ofc", "?")}
    summary["population"] = population_report(
        {b: g for b, g in group_trials(hs).items() if blocks is None or b in blocks}, full_runs)
    summary["errors"] = errors = errors + summary["errors"]
    summary["human_trials"] = [row for h in human.values() for row in h.rows]
    with staged(out) as stage:  # every file appears complete, summary.json last
        write_tables(summary, stage)
        summary["figures"] = [p.name for p in (
            figures.fig3_trials(human, sims, stage / "fig3_trials.png"),
            figures.fig4_errors(summary, stage / "fig4_errors.png"),
            figures.fig5_velocity(sims, stage / "fig5_velocity.png", human),
            figures.fig6_ratios(summary, stage / "fig6_peak_ratios.png"))]
        by_pb = {b: {p: h.trials for p, h in d.items()} for b, d in group_trials(hs).items()}
        if by_pb:
            rep = next((p for p in ("S1", *sorted(by_pb[min(by_pb)])) if p in by_pb[min(by_pb)]))
            model = {f"{sc['internal_model']} B{sc['block']}": sc["peak_ratios"] for sc in summary["scenarios"]}
            summary["population_figures"] = [pfig.save(f, stage / name).name for f, name in (
                (pfig.fig3_population(by_pb, full_runs, rep), "fig3_population.png"),
                (pfig.fig4_population(summary["population"]), "fig4_population.png"),
                (pfig.fig6_population(by_pb, model), "fig6_population.png"),
                (pfig.fig7_raw(_raw_trials(hs, _two_participants(by_pb, rep))), "fig7_raw.png"))]
        (stage / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
    return summary, errors


def _two_participants(by_pb: dict, first: str) -> list[str]:
    """The representative participant and the next one (by name) with trials in most blocks."""
    others = sorted({p for d in by_pb.values() for p in d} - {first},
                    key=lambda p: (-sum(p in d for d in by_pb.values()), p))
    return [first, *others[:1]]


def _raw_trials(hs, participants: list[str]) -> dict:
    """participant -> block -> [(t_s, model coordinates)] of the files as recorded (Fig 7)."""
    raw: dict = {}
    for row in hs.rows:
        if row["participant"] in participants:
            trial = load_trial(row["file"])
            raw.setdefault(row["participant"], {}).setdefault(row["block"], []).append(
                (trial.t_s, model_coordinates(trial)))
    return raw


class NoUsableInput(ValueError):
    """compare got no readable recording or no usable human trial."""


@contextlib.contextmanager
def staged(out: Path):
    """A temporary folder inside ``out`` to write into; on success its files are renamed into
    ``out`` (summary.json last), on any failure it is removed: no partial or 0-byte file is
    left in ``out``. Raises OSError naming ``out`` (e.g. a full disk)."""
    stage = Path(tempfile.mkdtemp(prefix=".partial-", dir=out))
    try:
        yield stage
        for f in sorted(stage.iterdir(), key=lambda f: f.name == "summary.json"):
            os.replace(f, out / f.name)
    except OSError as exc:
        raise OSError(exc.errno, f"cannot write the results into {out}: {exc.strerror or exc}") from exc
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def cmd_compare(args) -> int:
    created = not Path(args.out).exists()
    out = output_dir_or_none(args.out, args.force)
    if out is None:
        return 2
    try:
        summary, errors = run_compare(args.recordings, trial_paths(args.human), out, allow_partial=args.allow_partial)
    except (NoUsableInput, OSError) as exc:
        if created and not any(out.iterdir()):
            out.rmdir()  # leave no empty result folder behind
        print(f"error: {exc}", file=sys.stderr)
        return 1
    for e in errors:
        print(f"error: {e}", file=sys.stderr)
    print(f"{len(summary['scenarios'])} scenarios, {len(summary['human_trials'])} human trials -> {out}")
    return 1 if errors else 0


def main(argv: list[str] | None = None) -> int:
    ap = parser("python -m analysis", __doc__)
    sub = ap.add_subparsers(dest="command", required=True)
    h = sub.add_parser("human", help="per-trial facts of human trial files", formatter_class=ap.formatter_class)
    h.add_argument("files", nargs="+")
    h.add_argument("--json", help="write the per-trial facts to this JSON file")
    h.add_argument("--force", action="store_true")
    c = sub.add_parser("compare", help="recordings against human trials: tables, summary, figures",
                       formatter_class=ap.formatter_class)
    c.add_argument("--recordings", nargs="+", required=True, help="recordings (bag directories or .mcap)")
    c.add_argument("--human", nargs="+", default=[str(DATA_DIR)],
                   help="human trial CSV files or folders of them")
    c.add_argument("--out", required=True, help="new output folder")
    c.add_argument("--force", action="store_true", help="write into an existing non-empty folder")
    c.add_argument("--allow-partial", action="store_true",
                   help="analyse incomplete, truncated or corrupt recordings as far as they read")
    args = ap.parse_args(argv)
    return cmd_human(args) if args.command == "human" else cmd_compare(args)


if __name__ == "__main__":
    sys.exit(main())
