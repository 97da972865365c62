"""``terresoro gaits discover``: from a robot nobody has measured to its gait library.

Paper, control-architecture figure: "the Gait Synthesizer uses the motion data from the
Euler cycle experiments to build the Gait Library". The stages, each through the function
of its own command, in this process:

1. tours         (``gaits tour``) ``repeats`` Euler circuits of the robot's 2^N-state
                 digraph (the paper: five, of 16 states) through the bridge, recorded:
                 ``OUT/tours.mcap`` (and ``tours-resumeN.mcap`` after an interruption)
2. learn         (``gaits learn``) the N_s (N_s - 1) edge weights w_e = N(mu_e, Sigma_e)
                 (240; 56 on three limbs): ``OUT/primitives.json``
3. synthesize    (``gaits synthesize``) the gait BILP: ``OUT/synthesized.toml``, R and
                 T1..TN with their predicted motion and the synthesis record; each rotated
                 gait checked against the best cycle for its direction
                 (:mod:`agents.gaits.symmetry`), the predictions cross-validated over tours
                 (:mod:`agents.gaits.holdout`: free of the selection's optimism)
4. characterize  (``gaits characterize``) each of R, T1..TN run for ``cycles`` cycles; its
                 measured motion, spread and period: ``OUT/library.toml``, the library
                 for ``terresoro demo --gaits`` and ``terresoro eval --gaits``; a rotated
                 gait whose measured speed falls short is replaced and run again
5. figure        the learned edges and the chosen gaits, predicted against measured (and,
                 on the sim, the learned means against the sim's true ones):
                 ``OUT/discover.png``

``OUT/discover.json`` keeps the options that define the run and what is complete; the
same command with the same ``OUT`` goes on where it stopped (Ctrl-C, a lost bridge): done
stages are skipped, the tours go on from the last completed edge, a gait whose
characterization did not complete runs again.

The robot is ``robot_kind`` (``--robot-kind``); ``surface`` names the library's floor and,
on the sim, the motion model the body runs (the three-limb robot's model of that surface; on
the four-limb sim a motion model named as a synthetic surface); ``broken_limb`` K breaks
limb K in the sim's body and synthesizes with it kept relaxed.

With ``sim`` the command starts the simulated robot itself (:class:`SimStack`: router,
sim body, emulated board, bridge) on an open floor (``OUT/floor.toml``, 10 m square
without obstacles, so that neither a tour nor a 120-cycle gait meets a wall); without it,
it drives the agents already on the bus (a real robot: its bridge and camera).
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["DiscoverOptions", "DiscoverError", "run_discover", "discover_main", "STAGES"]

STAGES = ("tours", "learn", "synthesize", "characterize", "figure")
LIBRARY_GAITS = ("R", "T1", "T2", "T3", "T4")  # the paper's robot; N limbs: R, T1..TN
FLOOR_SIZE = 10.0  # m, the sim's open floor for discovery

Say = Callable[[str], None]


class DiscoverError(RuntimeError):
    """A discovery that cannot go on (interrupted, an agent missing, a stage failed); what
    is done stays in OUT and the same command resumes."""


@dataclass
class DiscoverOptions:
    """What ``terresoro gaits discover`` runs (``identity`` must match on resuming)."""

    out: str = "discover"
    sim: bool = False
    speed: float = 1.0  # sim speed-up (with a real robot: 1)
    repeats: int = 5
    seed: int = 0  # of the tours
    sim_seed: int = 0  # of the simulated body
    robot_model: str = ""  # sim: default, a model file or a variant
    dialect: str = ""  # sim: the emulated board's firmware ("": legacy if the robot has it)
    poses: str = ""  # "camera" | "truth"; "" = truth on the sim, camera on a robot
    cycles: int = 120  # per gait, as the paper
    chunk: int = 10  # cycles per characterize command
    redo: str = ""  # a stage to run again, with every later one (e.g. other weights)
    config: str | None = None
    set: list[str] = field(default_factory=list)
    robot_kind: str = "terresoro4"  # --robot-kind: the robot description
    # the library's surface; on the sim the motion model of that surface (module doc)
    surface: str = ""
    broken_limb: int = 0  # sim: the body ignores limb K; synthesis keeps it relaxed

    def __post_init__(self) -> None:
        from common.robot import load_robot

        self.robot = load_robot(self.robot_kind)  # RobotError (a ValueError): a clear line
        if not self.dialect:
            self.dialect = "legacy" if "legacy" in self.robot.dialects else self.robot.dialects[0]
        if self.dialect not in self.robot.dialects:
            raise ValueError(
                f"--dialect {self.dialect}: robot {self.robot.name}'s firmware speaks "
                f"{', '.join(self.robot.dialects)}"
            )
        if self.broken_limb and not 1 <= self.broken_limb <= self.robot.limbs:
            raise ValueError(
                f"--broken-limb {self.broken_limb}: robot {self.robot.name} has limbs "
                f"1..{self.robot.limbs}"
            )
        if self.sim and not self.surface and not self.robot_model and self.robot.n_states != 16:
            from agents.sim.model import default_surface

            self.surface = default_surface(self.robot)  # the floor the sim will run on
        # (A real robot: the surface only names the library's floor.)
        if self.sim and self.surface and self.robot.n_states == 16 and self.robot_model:
            raise ValueError(
                f"--surface {self.surface} with --robot-model {self.robot_model}: on the "
                "four-limb sim a surface is a motion model; give one of them"
            )
        if not self.poses:
            self.poses = "truth" if self.sim else "camera"
        if self.poses not in ("camera", "truth"):
            raise ValueError(f"--poses must be camera or truth, got {self.poses!r}")
        if self.sim and self.poses == "camera":
            raise ValueError(
                "--poses camera with --sim: the simulated camera sees the shipped worlds' "
                "2 x 1.15 m floor, too small for 120 cycles of a gait (discovery runs on a "
                "10 m floor); on the sim use the truth (the default)"
            )
        if not self.speed > 0:
            raise ValueError(f"--speed must be > 0, got {self.speed}")
        if self.repeats < 3:
            raise ValueError(
                f"--repeats must be at least 3 (the spread of every edge, and a trial that "
                f"disagrees with the others, need three tours), got {self.repeats}"
            )
        if self.cycles < 3:
            raise ValueError(f"--cycles must be at least 3, got {self.cycles}")
        if self.redo and self.redo not in STAGES[1:]:
            raise ValueError(
                f"--redo must be one of {', '.join(STAGES[1:])} (new tours: another --out), got {self.redo!r}"
            )

    def identity(self) -> dict:
        """The options that define the robot and the data: a resumed run must keep them."""
        keys = ("sim", "robot_model", "sim_seed", "seed", "repeats", "poses", "cycles")
        out = {k: getattr(self, k) for k in keys}
        # Only where they differ from the paper's robot, so older discoveries resume.
        for k, default in (("robot_kind", "terresoro4"), ("surface", ""), ("broken_limb", 0)):
            if getattr(self, k) != default:
                out[k] = getattr(self, k)
        return out

    @property
    def labels(self) -> tuple[str, ...]:
        """The library's gaits: R, T1..TN of the robot."""
        return ("R", *(f"T{k + 1}" for k in range(self.robot.limbs)))

    @property
    def sim_model(self) -> str:
        """The sim's ``--robot-model``: on the four-limb sim ``--surface`` names a motion
        model (a synthetic surface: ``default``, a file, a variant such as ``variant:3``);
        the three-limb sim has a model per real surface (``[sim] surface``)."""
        if self.surface and self.robot.n_states == 16:
            return self.surface
        return self.robot_model


class _State:
    """``OUT/discover.json``: the options and what is complete (written after each step)."""

    def __init__(self, out: Path, opts: DiscoverOptions):
        self.path = out / "discover.json"
        # "recordings": the tour files this discovery recorded (None: a discover.json from
        # before they were listed, whose files are taken as its own).
        self.doc = {"options": opts.identity(), "done": {}, "gaits": {}, "figures": {},
                    "recordings": []}  # fmt: skip
        if self.path.exists():
            old = json.loads(self.path.read_text(encoding="utf-8"))
            mine = opts.identity()
            theirs = old.get("options", {})
            diff = {k: (theirs.get(k), mine.get(k)) for k in {*theirs, *mine}
                    if mine.get(k) != theirs.get(k)}  # fmt: skip
            if diff:
                what = "; ".join(f"{k} was {a!r}, now {b!r}" for k, (a, b) in diff.items())
                raise ValueError(
                    f"{out} holds a discovery with other options ({what}): give the same "
                    f"options to resume it, or another --out"
                )
            keep = ("done", "gaits", "figures", "solved", "symmetry_measured")
            self.doc.update({k: old[k] for k in keep if k in old})
            self.doc["recordings"] = old.get("recordings")

        self._began: dict[str, float] = {}

    def redo(self, stage: str, out: Path) -> None:
        """Forget ``stage`` and every later one (their files are kept or set aside)."""
        later = STAGES[STAGES.index(stage) :]
        for st in later:
            self.doc["done"].pop(st, None)
        if "synthesize" in later:
            self.doc.pop("solved", None)  # the symmetry check decides again
        if "characterize" in later:
            self.doc.pop("symmetry_measured", None)
            self.doc["gaits"] = {}
            lib = out / "library.toml"
            if lib.exists():  # the measured library of the earlier run, kept beside
                lib.replace(out / "library.previous.toml")
        self.save()

    def recording(self, name: str) -> None:
        """The tour file ``name`` of OUT is being recorded by this discovery."""
        known = self.doc.get("recordings")
        if known is None:  # an older discover.json: its files so far were its own
            known = [p.name for p in tour_files(self.path.parent)]
        self.doc["recordings"] = [*dict.fromkeys([*known, name])]
        self.save()

    def done(self, stage: str) -> bool:
        return bool(self.doc["done"].get(stage))

    def begin(self, stage: str) -> None:
        self._began[stage] = time.monotonic()

    def mark(self, stage: str, **info) -> None:
        """``stage`` is complete; with its wall time since :meth:`begin` in this run."""
        info["at"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
        if stage in self._began:
            info["seconds"] = round(time.monotonic() - self._began[stage], 2)
        self.doc["done"][stage] = info
        self.save()

    def save(self) -> None:
        tmp = self.path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(self.doc, indent=1) + "\n", encoding="utf-8")
        tmp.replace(self.path)


def tour_files(out: Path) -> list[Path]:
    """The tour recordings of ``out`` in the order they were made."""
    first = out / "tours.mcap"
    if not first.exists():
        return []
    rest = sorted(out.glob("tours-resume*.mcap"), key=lambda p: int(p.stem.rsplit("e", 1)[1]))
    return [first, *rest]


def check_tour_files(opts: DiscoverOptions, state: _State, out: Path) -> None:
    """Refuse (ValueError naming the file) tour recordings in ``out`` that this discovery
    did not record, that hold tours of other settings, or that are no tour log at all: the
    tours resume from them, and another robot's would pass for this one's."""
    from agents.gaits.tour import TourError, read_progress

    files = tour_files(out)
    known = state.doc.get("recordings")
    for f in files:
        if known is not None and f.name not in known:
            raise ValueError(
                f"{f}: not recorded by this discovery ({state.path} does not list it; "
                f"another robot's tours, or another command's?): move it out of {out}, or "
                f"give another --out"
            )
    if not files:
        return
    try:
        plan, _ = read_progress(files[0])
    except TourError as e:
        raise ValueError(f"{e}: the tours cannot resume from it; move it out of {out}, or "
                         f"give another --out") from None  # fmt: skip
    if (plan.seed, plan.repeats) != (opts.seed, opts.repeats):
        raise ValueError(
            f"{files[0]}: tours of seed {plan.seed} and {plan.repeats} repeats, not this "
            f"discovery's (seed {opts.seed}, {opts.repeats} repeats): give the same options "
            f"to resume it, or another --out"
        )


def write_floor(path: Path) -> Path:
    """An open floor of ``FLOOR_SIZE`` m, the robot starting at its centre."""
    c = FLOOR_SIZE / 2
    path.write_text(
        'name = "floor"\n'
        'description = "an open floor for gait discovery (terresoro gaits discover): no '
        'obstacles"\n'
        f"width = {FLOOR_SIZE}\nheight = {FLOOR_SIZE}\nstart = [{c}, {c}, 0.0]\n",
        encoding="utf-8",
    )
    return path


def run_discover(
    opts: DiscoverOptions, cfg, stop: threading.Event | None = None, say: Say = print
) -> Path:
    """Run (or resume) every stage; returns the library file. Raises DiscoverError when a
    stage cannot complete (what is done is kept). ``redo``: run that stage and every
    later one again (e.g. ``synthesize`` with other weights: the tours are kept)."""
    stop = stop or threading.Event()
    out = Path(opts.out)
    out.mkdir(parents=True, exist_ok=True)
    state = _State(out, opts)
    if not state.done("tours"):
        check_tour_files(opts, state, out)  # before anything starts
    if opts.redo:
        state.redo(opts.redo, out)
    state.save()
    needs_robot = not state.done("tours") or not state.done("characterize")
    stack = bus = None
    t0 = time.monotonic()
    try:
        if needs_robot:
            bus, stack = _connect(opts, cfg, out, stop, say)
        _stage_tours(opts, state, out, bus, stop, say)
        prims = _stage_learn(opts, state, out, say)
        result = _stage_synthesize(opts, state, out, prims, cfg, say)
        library = _stage_characterize(opts, state, out, cfg, stop, say)
        if _measured_symmetry(prims, result, state, out, say):
            library = _stage_characterize(opts, state, out, cfg, stop, say)
    finally:
        if bus is not None:
            bus.close()
        if stack is not None:
            stack.stop()
    compare_library(result, library, cfg.synthesis, say)
    _stage_figure(opts, state, out, result, prims, library, cfg, say)
    say(f"discover: done in {time.monotonic() - t0:.0f} s wall; library {library}")
    return library


def _header(state: _State, stage: str, text: str, say: Say) -> None:
    state.begin(stage)
    say(f"[{STAGES.index(stage) + 1}/{len(STAGES)}] {stage}: {text}")


def _connect(opts, cfg, out: Path, stop, say):
    """(bus, stack): the sim started here, or the bus of the agents already running."""
    from common.bus import Bus, BusConfig

    stack = None
    connect = list(cfg.bus.connect)
    if opts.sim:
        from agents.gaits.sim_stack import SimOptions, SimStack

        floor = write_floor(out / "floor.toml")
        overrides = list(opts.set)
        if opts.surface and opts.robot.n_states != 16:
            overrides.append(f"sim.surface={opts.surface}")
        if opts.broken_limb:
            overrides.append(f"sim.broken_limb={opts.broken_limb}")
        sim = SimOptions(
            speed=opts.speed, dialect=opts.dialect, world=str(floor.resolve()),
            robot_model=opts.sim_model or None, seed=opts.sim_seed,
            frames=opts.poses == "camera", config=opts.config, overrides=tuple(overrides),
            robot_kind=opts.robot_kind if opts.robot_kind != "terresoro4" else None,
        )  # fmt: skip
        stack = SimStack(sim, out / "logs")
        floor_of = f", surface {opts.surface}" if opts.surface else ""
        broken = f", limb {opts.broken_limb} broken" if opts.broken_limb else ""
        say(
            f"discover: starting the simulated robot ({opts.robot.name}, {opts.sim_model or 'default'} "
            f"model{floor_of}{broken}, speed {opts.speed:g}x, {opts.dialect} board; logs in "
            f"{out / 'logs'})"
        )
        try:
            connect = [stack.start(stop)]
        except RuntimeError as e:
            stack.stop()
            raise DiscoverError(str(e)) from None
        cfg.bus.connect = connect  # characterize opens its own session from cfg
    try:
        bus = Bus(BusConfig(mode="client", connect=connect), agent="discover")
    except Exception:
        if stack is not None:
            stack.stop()
        raise
    return bus, stack


def _stage_tours(opts, state: _State, out: Path, bus, stop, say: Say) -> None:
    from agents.gaits.tour import (
        TourError,
        _bar,
        _wait_for,
        plan_tours,
        read_progress,
        resume_path,
        run_tours,
    )
    from common.processes import ProcessSet

    files = tour_files(out)
    if state.done("tours"):
        _header(state, "tours", f"done ({', '.join(p.name for p in files)})", say)
        return
    if files:
        plan, done = read_progress(files[0])
        for f in files[1:]:
            try:
                for name, n in read_progress(f)[1].items():
                    done[name] = max(done[name], n)
            except TourError:
                pass  # a resumed recording cut before its plan: nothing of it completed
        rec = resume_path(files[-1])
        text = f"resuming, {sum(done.values())}/{plan.edges} edges done"
    else:
        n_states = opts.robot.n_states
        plan = plan_tours(opts.repeats, opts.seed, n_states)
        done, rec = {}, out / "tours.mcap"
        text = f"{opts.repeats} Euler tours of {n_states * (n_states - 1)} edges (seed {opts.seed})"
    _header(state, "tours", f"{text}, recording to {rec.name}", say)
    state.recording(rec.name)
    recorder = ProcessSet(out / "logs")
    argv = ["record", "-o", str(rec.resolve())]
    for ep in bus.cfg.connect:
        argv += ["--connect", ep]
    from common.progress import ProgressLine

    bar = ProgressLine()
    try:
        recorder.start("recorder", *argv)
        try:
            _wait_for(bus, "recorder", 20, stop, recorder)
            _wait_for(bus, "actuator", 30, stop, None)
            reached = run_tours(
                bus, plan, done, stop=stop, state_duration=opts.robot.transition_time,
                progress=lambda n, t, s, name: bar.show(_bar(n, t, s, name), n / max(t, 1)),
            )  # fmt: skip
        except TourError as e:
            raise DiscoverError(f"tours: {e}") from None
        finally:
            bar.end()
            time.sleep(0.3)  # the last statuses reach the recorder before it stops
    finally:
        recorder.stop_all()
    edges = sum(reached.values())
    if edges < plan.edges:
        raise DiscoverError(f"tours: interrupted at {edges}/{plan.edges} edges")
    state.mark("tours", files=[p.name for p in tour_files(out)], edges=edges)


def _stage_learn(opts, state: _State, out: Path, say: Say):
    from agents.gaits.learn import LearnError
    from agents.gaits.learn_command import learn_recordings
    from common.primitives import load_primitives

    path = out / "primitives.json"
    if state.done("learn") and path.exists():
        _header(state, "learn", f"done ({path.name})", say)
        return load_primitives(path)
    files = tour_files(out)
    m = opts.robot.n_states * (opts.robot.n_states - 1)
    _header(state, "learn", f"the {m} edge weights from {', '.join(p.name for p in files)}", say)
    kw = dict(poses=opts.poses, n_states=opts.robot.n_states, robot=opts.robot_kind,
              surface=opts.surface)  # fmt: skip
    try:
        prims = learn_recordings(files, say=lambda s: say("  " + s), **kw)
        used, total = sum(1 for t in prims.trials if t["used"]), len(prims.trials)
    except LearnError as e:
        if "every trial disagrees" not in str(e):
            raise
        used, total = 0, len(files)
    if 2 * used < total:
        # The agreement test finds a damaged trial among good ones; when most disagree it is
        # the robot (a broken limb leaves few distinct motions against the same noise).
        say(f"  only {used} of the trials agree with the others: the robot's "
            "edges differ little against their noise, not a damaged trial; keeping them all")  # fmt: skip
        prims = learn_recordings(files, say=lambda s: None, keep_all=True, **kw)
    for t in prims.trials:
        if not t["used"] or t.get("reason"):
            say(f"  trial {t['source']}: {t['reason']}")
    prims.save(path)
    say(f"  learned {int((prims.n > 0).sum())} of {prims.n_edges} edges, {int(prims.n.min())}-"
        f"{int(prims.n.max())} samples each; wrote {path}")  # fmt: skip
    state.mark("learn", file=path.name)
    return prims


def _stage_synthesize(opts, state: _State, out: Path, prims, cfg, say: Say):
    from agents.gaits.cli import format_gaits
    from agents.gaits.library_file import save_library
    from agents.gaits.synthesis import synthesize

    path = out / "synthesized.toml"
    _header(state, "synthesize", f"the gait BILP (R, T1..T{opts.robot.limbs})" + (
        " (done; solved again for the figure)" if state.done("synthesize") else ""), say)  # fmt: skip
    result = synthesize(prims, cfg.synthesis, log=lambda s: say("  " + s),
                        robot=opts.robot_kind, surface=opts.surface or None,
                        broken_limb=opts.broken_limb or None)  # fmt: skip
    _check_symmetry(prims, result, state, say)
    _cross_validate(prims, result, say)
    if not state.done("synthesize"):
        save_library(result, path, name=f"{out.name}",
                     made_by=f"terresoro gaits discover ({out / 'primitives.json'})")  # fmt: skip
        for line in format_gaits(result).splitlines():
            say("  " + line)
        say(f"  wrote {path}")
        state.mark("synthesize", file=path.name)
    return result


def _stage_characterize(opts, state: _State, out: Path, cfg, stop, say: Say) -> Path:
    from agents.gaits.characterize import characterize_main

    lib = out / "library.toml"
    if not lib.exists():
        shutil.copyfile(out / "synthesized.toml", lib)
    gaits = state.doc["gaits"]
    if state.done("characterize"):
        _header(state, "characterize", f"done ({lib.name})", say)
        return lib
    todo = [g for g in opts.labels if not gaits.get(g)]
    _header(state, "characterize", f"{opts.cycles} cycles of each of {', '.join(todo)}", say)
    for k, label in enumerate(todo):
        if stop.is_set():
            break
        say(f"  [{k + 1}/{len(todo)}] {label}")
        rec = out / f"characterize-{label}.mcap"
        n = 2
        while rec.exists():  # an interrupted attempt's recording is kept
            rec, n = out / f"characterize-{label}-{n}.mcap", n + 1
        ns = argparse.Namespace(
            gait=label, cycles=opts.cycles, library=str(lib), out=str(lib), chunk=opts.chunk,
            record=str(rec), no_record=False, timeout=0.0, poses=opts.poses, speed=opts.speed,
        )  # fmt: skip
        code = characterize_main(ns, cfg, stop=stop)
        if stop.is_set():
            raise DiscoverError(f"characterize: interrupted during {label}")
        if code != 0:
            raise DiscoverError(f"characterize: gait {label} failed (exit {code})")
        gaits[label] = rec.name
        state.save()
    state.mark("characterize", file=lib.name)
    return lib


def _check_symmetry(prims, result, state: _State, say: Say) -> None:
    """T2..TN derived by rotating T1's limbs, against the best cycle for their direction
    (agents/gaits/symmetry.py): replaced where they fall short as predicted, or where a
    measurement already did (``discover.json`` "solved")."""
    from agents.gaits.selection_checks import check_symmetry

    check_symmetry(prims, result, say, force=tuple(state.doc.get("solved", {})))


def _measured_symmetry(prims, result, state: _State, out: Path, say: Say) -> bool:
    """After characterization: a rotated gait whose *measured* speed falls short of the best
    cycle for its direction is replaced by that cycle in both library files and
    characterized again (True when one was)."""
    from agents.gaits.symmetry import check_rotated
    from common.gaits import load_library

    if result.broken_limb or state.doc.get("symmetry_measured"):
        return False
    lib = load_library(out / "library.toml")
    measured = {lb: np.asarray(lib[lb].mean) for lb in result.labels[2:]}
    reps = [r for r in check_rotated(prims, result, measured=measured) if r.replace]
    for rep in reps:
        say("  symmetry, as measured: " + rep.line())
        rep.solved.predicted_var = np.diagonal(rep.solved.cov) / max(prims.samples.shape[0], 1)
        for name in ("synthesized.toml", "library.toml"):
            _replace_gait(out / name, rep.solved.to_gait())
        state.doc.setdefault("solved", {})[rep.label] = "measured"
        state.doc["gaits"].pop(rep.label, None)
    state.doc["symmetry_measured"] = True
    if reps:
        state.doc["done"].pop("characterize", None)
    state.save()
    return bool(reps)


def _replace_gait(path: Path, gait) -> None:
    """The gait of ``gait.label`` in library file ``path`` replaced (other tables kept)."""
    import tomllib

    from common import toml_file
    from common.gaits import LIBRARY_HEADER, gait_table

    data = tomllib.loads(path.read_text(encoding="utf-8"))
    # The gait's table alone (a library of one gait would be refused: it has no rotation).
    table = gait_table(gait)
    data["gait"] = [table if t.get("label") == gait.label else t for t in data["gait"]]
    toml_file.write_text(path, toml_file.dumps(data, LIBRARY_HEADER))


def _cross_validate(prims, result, say: Say) -> None:
    """The library's predictions from tours the selection did not see (agents/gaits/holdout.py)."""
    from agents.gaits.selection_checks import cross_validate

    cross_validate(prims, result, say)


Z_INTERVAL = 3.0  # a measured mean outside predicted +- 3 sigma (any axis) warns


def compare_library(result, library: Path, weights, say: Say) -> list[str]:
    """Print each gait predicted beside measured (in-sample, i.e. from the learned means of
    every tour, and, where :func:`_cross_validate` ran, from tours the selection did not
    see); return (and print) a warning for every gait whose measured mean leaves its
    predicted interval (``Z_INTERVAL`` sigma on an axis: the prediction's variance and the
    measured mean's), and for every translation gait that turns more than the synthesis
    bound as measured (T2..TN are T1 with the limbs rotated: the robot may not be
    symmetric)."""
    from common.gaits import load_library

    lib = load_library(library)
    say(f"  {'gait':<5} {'states':<14} {'predicted dx, dy cm, dth deg':>30} "
        f"{'debiased':>24} {'measured dx, dy cm, dth deg':>30}")  # fmt: skip
    warnings = []
    for label in result.labels:
        g, m = result.by_label(label), lib[label]
        p, q = np.asarray(g.mean), np.asarray(m.mean)
        ins = p if g.in_sample is None else g.in_sample
        say(f"  {label:<5} {' '.join(map(str, g.states)):<14} {_fmt(ins):>30} "
            f"{_fmt(p) if g.in_sample is not None else '(in-sample)':>24} {_fmt(q):>30} "
            f"({m.cycles_measured} cycles)")  # fmt: skip
        var = g.predicted_var if g.predicted_var is not None else np.zeros(3)
        var = var + np.diagonal(np.asarray(m.cov, dtype=float)) / max(m.cycles_measured, 1)
        z = np.abs(q - p) / np.sqrt(np.maximum(var, 1e-18))
        if np.any(z > Z_INTERVAL):
            k = int(np.argmax(z))
            axis = ("dx", "dy", "dtheta")[k]
            unit, f = ("deg", math.degrees) if k == 2 else ("cm", lambda v: v * 100)
            warnings.append(
                f"{label} measured {axis} {f(q[k]):.2f} {unit} a cycle, outside its predicted "
                f"interval {f(p[k]):.2f} +- {f(Z_INTERVAL * math.sqrt(var[k])):.2f} {unit}"
                + (" (derived by symmetry: this robot's limbs may differ)"
                   if g.source != "BILP" else "")
            )  # fmt: skip
        if g.kind == "translation" and abs(math.degrees(q[2])) > weights.eps_theta_deg:
            warnings.append(
                f"{label} turns {math.degrees(q[2]):.1f} deg a cycle as measured (predicted "
                f"{math.degrees(p[2]):.1f}), more than the synthesis bound of "
                f"{weights.eps_theta_deg:g} deg"
            )
    for w in warnings:
        say("  warning: " + w)
    return warnings


def _fmt(v) -> str:
    return f"{v[0] * 100:7.2f} {v[1] * 100:7.2f} {math.degrees(v[2]):7.1f}"


def _stage_figure(opts, state: _State, out: Path, result, prims, library: Path, cfg, say: Say):
    from agents.gaits.figure import discover_figure
    from common.figures import save_figure
    from common.gaits import load_library

    png = out / "discover.png"
    _header(state, "figure", f"the learned edges and the chosen gaits: {png}", say)
    true = None
    if opts.sim:
        true = _true_primitives(opts, cfg)
    save_figure(discover_figure(result, prims, load_library(library), true=true), png)
    state.mark("figure", file=png.name)


def _true_primitives(opts, cfg):
    """The simulated robot's true edge means (for the figure's agreement panel): the model
    the sim ran (``[sim] surface`` for the three-limb robot), with the broken limb's curl
    ignored as the body ignores it."""
    from agents.sim.model import robot_model
    from agents.sim.variants import is_variant, load_variant, model_primitives

    name = opts.sim_model or "default"
    if is_variant(name):
        model = load_variant(name)
    else:
        surface = opts.surface if opts.robot.n_states != 16 else cfg.sim.surface
        model = robot_model(name, opts.robot, surface)
    prims = model_primitives(model)
    if opts.broken_limb:
        prims = broken_primitives(prims, opts.robot.limbs, opts.broken_limb)
    return prims


def broken_primitives(prims, limbs: int, limb: int):
    """The table of a body that ignores limb ``limb``: edge i -> j moves as i' -> j' (both
    with that limb relaxed), not at all when only that limb changes."""
    import numpy as np

    from common.primitives import Primitives, edge_label, edge_of

    mask = 1 << (limbs - limb)
    mean, cov = np.zeros_like(prims.mean), np.zeros_like(prims.cov)
    n = prims.n.copy()
    for e in range(prims.n_edges):
        i, j = (((s - 1) & ~mask) + 1 for s in edge_of(e + 1, prims.n_states))
        if i != j:
            k = edge_label(i, j, prims.n_states) - 1
            mean[e], cov[e] = prims.mean[k], prims.cov[k]
        else:
            n[e] = 0  # the body does not move: no spread to compare a learned mean with
    return Primitives(mean, cov, n, robot=prims.robot, surface=prims.surface)


def discover_main(args, cfg) -> int:
    """The command (``agents/gaits/cli.py`` registers it): 0 with a library, 1 when a stage
    could not complete (``OUT`` resumes it)."""
    from common.lifecycle import install_stop_handlers

    opts = DiscoverOptions(
        out=args.out, sim=args.sim, speed=args.speed, repeats=args.repeats, seed=args.seed,
        sim_seed=args.sim_seed, robot_model=args.robot_model or "", dialect=args.dialect or "",
        poses=args.poses or "", cycles=args.cycles, chunk=args.chunk, redo=args.redo or "",
        config=args.config, set=list(args.set or ()), robot_kind=cfg.robot.kind,
        surface=getattr(args, "surface", None) or "", broken_limb=getattr(args, "broken_limb", 0) or 0,
    )  # fmt: skip
    stop = install_stop_handlers()
    try:
        lib = run_discover(opts, cfg, stop)
    except DiscoverError as e:
        print(f"\nterresoro gaits discover: {e}; run the same command again to resume "
              f"({opts.out}/discover.json says what is done)", file=sys.stderr)  # fmt: skip
        return 1
    robot = f" --robot-model {opts.robot_model}" if opts.robot_model else ""
    if opts.robot_kind != "terresoro4":
        robot += f" --robot-kind {opts.robot_kind}"
        if opts.sim and opts.surface:
            robot += f" --surface {opts.surface}"
    elif opts.sim and opts.surface:
        robot += f" --robot-model {opts.surface}"

    broken = f" --set sim.broken_limb={opts.broken_limb}" if opts.broken_limb else ""
    print(f"use it: terresoro demo --gaits {lib}{robot}{broken}\n"
          f"        terresoro eval --gaits {lib}{robot} --world world1 --runs 50\n"
          "        (--set planner.mode=risk plans with the gaits' measured spread)")  # fmt: skip
    return 0
