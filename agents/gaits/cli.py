"""``terresoro gaits synthesize``: primitives file -> gait library (BILP, docs/gaits.md)."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from common.cliflags import config_from_args, guarded

__all__ = ["add_synthesize", "synthesize_main"]


def add_synthesize(gsub: argparse._SubParsersAction, parent: argparse.ArgumentParser) -> None:
    """Add ``synthesize`` to the ``terresoro gaits`` group."""
    c = gsub.add_parser(
        "synthesize",
        parents=[parent],
        help="synthesize a gait library (R, T1..T4) from learned motion primitives",
        description="Solve the gait BILP (docs/gaits.md, 'Synthesis') on a primitives file: a "
        "translation gait for every direction of [synthesis] directions_deg and a rotation "
        "gait for both senses, to proven optimality; T1 = the best translation, T2..T4 = T1 "
        "with limb bits rotated right by 1..3, R = the rotation that turns more. Writes a gait "
        "library loadable by `terresoro demo --gaits FILE` and the planner. Weights: "
        "--set synthesis.alpha_t=2 etc.",
    )
    c.add_argument(
        "--primitives",
        required=True,
        metavar="FILE",
        help="learned primitives (.json from `gaits learn`) or a reference-format .npz "
        "(trials x 240 x 3, cm, rad, image axes)",
    )
    c.add_argument("-o", "--out", default="library.toml", help="library file (library.toml)")
    c.add_argument("--name", help="library name (default: the file's stem)")
    c.add_argument(
        "--drop-trial",
        type=int,
        action="append",
        default=[],
        metavar="N",
        help="leave out trial N (1-based) of an .npz file, repeatable",
    )
    c.add_argument(
        "--drop-outliers",
        action="store_true",
        help="leave out the .npz trials that disagree with the others (agents/gaits/outliers.py)",
    )
    c.add_argument(
        "--png",
        metavar="FILE",
        help="draw the learned edges and every gait's predicted path (.png, .pdf or .svg)",
    )
    c.add_argument("--json", action="store_true", help="print the solved gaits as JSON only")
    c.set_defaults(func=guarded(cmd_synthesize))


def cmd_synthesize(args: argparse.Namespace) -> int:
    return synthesize_main(args, config_from_args(args))


def _load(args, say):
    from agents.gaits.outliers import disagreeing_trials, trial_agreement
    from common.primitives import load_primitives, load_reference_npz

    path = Path(args.primitives)
    drop = [n - 1 for n in args.drop_trial]
    if path.suffix != ".npz":
        if drop or args.drop_outliers:
            raise ValueError("--drop-trial and --drop-outliers apply to .npz files only")
        return load_primitives(path)
    everything = load_reference_npz(path)
    t = len(everything.trials)
    bad = [n + 1 for n in drop if not 0 <= n < t]
    if bad:
        raise ValueError(f"--drop-trial {bad[0]}: {path} has trials 1..{t}")
    if args.drop_outliers:
        score = trial_agreement(everything.samples)
        out = disagreeing_trials(everything.samples)
        for k in out:
            say(
                f"trial {k + 1} of {path.name} disagrees with the others (agreement {score[k]:.2f}): left out"
            )
        drop = sorted(set(drop) | set(out))
    return load_reference_npz(path, drop) if drop else everything


def synthesize_main(args, cfg) -> int:
    """The command: load, synthesize, write the library, print a table or the JSON."""
    from agents.gaits.library_file import save_library
    from agents.gaits.synthesis import synthesize

    def say(text: str) -> None:
        print(text, file=sys.stderr, flush=True)

    prims = _load(args, say)
    used = [t["source"] for t in prims.trials if t.get("used", True)]
    say(f"primitives: {args.primitives}" + (f" ({len(used)} trials used)" if used else ""))
    result = synthesize(prims, cfg.synthesis, log=say)
    out = Path(args.out)
    made_by = "terresoro gaits synthesize --primitives " + str(args.primitives)
    save_library(result, out, name=args.name or out.stem, made_by=made_by)
    say(f"wrote {out} (R, T1..T4)")
    if args.png:
        from agents.gaits.figure import synthesis_figure
        from common.figures import save_figure

        save_figure(synthesis_figure(result, prims), args.png)
        say(f"wrote {args.png}")
    if args.json:
        print(json.dumps(result.to_json()))
        return 0
    print(format_gaits(result))
    return 0


def format_gaits(result) -> str:
    """A table of every solved gait (cm, deg per cycle)."""
    head = f"{'gait':<9} {'label':<5} {'states':<24} {'objective':>9} {'dx cm':>7} {'dy cm':>7} {'dth deg':>8} {'cuts':>5}"
    lines = [head, "-" * len(head)]
    for g in result.gaits:
        m = g.mean
        lines.append(
            f"{g.name:<9} {g.label:<5} {' '.join(map(str, g.states)):<24} {g.objective:>9.3f} "
            f"{m[0] * 100:>7.2f} {m[1] * 100:>7.2f} {math.degrees(m[2]):>8.2f} {g.cuts:>5}"
        )
    lines.append("motion per cycle: SE(2) product of the mean edge poses (body frame, y up)")
    return "\n".join(lines)
