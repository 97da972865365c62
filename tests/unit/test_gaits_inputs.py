"""Issue 24: a file handed to the wrong ``terresoro gaits`` command says what it is and
which command takes it; trial numbers count from 1 in every flag; ``learn.png`` has a dy
panel."""

from __future__ import annotations

import json

import numpy as np
import pytest

from agents.cli import main
from agents.gaits.euler import euler_circuit
from agents.gaits.file_kinds import sniff
from agents.gaits.learn import Trial, learn
from agents.gaits.synthetic import random_edges, tour_messages
from agents.recorder.log_writer import LogWriter
from common.messages import GaitCommand


def _write(path, msgs):
    log = LogWriter(path)
    for key, msg, when in msgs:
        log.write(key, msg.encode(), when)
    log.close()
    return path


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """A tour log (as `gaits tour` records) and a demo-like log: the same poses and state
    changes, but its gait commands are the planner's gait cycles, not tour sequences."""
    d = tmp_path_factory.mktemp("logs")
    msgs, _ = tour_messages([euler_circuit(0)], random_edges(1))
    tour = _write(d / "tours.mcap", msgs)
    demo = []
    for key, msg, when in msgs:
        if isinstance(msg, GaitCommand):
            msg = GaitCommand(gait="T1", states=[1, 2, 4, 3], cycles=10,
                              command_id=msg.command_id, source="planner")  # fmt: skip
        demo.append((key, msg, when))
    return tour, _write(d / "demo.mcap", demo)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """A reference-format table (trials x 240 x 3, cm, rad) of 4 agreeing trials."""
    rng = np.random.default_rng(0)
    base = rng.normal(0.0, [0.4, 0.4, 0.05], size=(240, 3))
    raw = base + rng.normal(0.0, [0.02, 0.02, 0.003], size=(4, 240, 3))
    path = tmp_path_factory.mktemp("ref") / "motion_primitives.npz"
    np.savez(path, primitives=raw)
    return path


def test_the_kinds_are_read_from_the_content(logs, reference, tmp_path, capsys):
    tour, _ = logs
    renamed = tmp_path / "tours.json"
    renamed.write_bytes(tour.read_bytes())
    assert sniff(renamed) == "mcap"
    assert sniff(reference) == "reference"
    assert sniff("gaits/published.toml") == "library"
    assert sniff(tmp_path / "nothing.json") == "missing"
    from agents.recorder.export import export_foxglove

    export_foxglove(tour, tmp_path / "tours.foxglove.mcap")
    assert sniff(tmp_path / "tours.foxglove.mcap") == "foxglove"
    assert main(["gaits", "learn", str(tmp_path / "tours.foxglove.mcap")]) == 2
    assert "is a Foxglove export" in capsys.readouterr().err


def test_learn_refuses_a_demo_log_naming_what_it_holds(logs, capsys):
    _, demo = logs
    with _no_warnings():
        rc = main(["gaits", "learn", str(demo)])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "holds no Euler tour" in err and "T1 from planner" in err
    assert "gait/command" in err and "pose" in err  # what the log holds
    assert "gaits tour" in err and "gaits discover" in err
    assert "learned" not in err


class _no_warnings:
    """No numpy RuntimeWarning may escape (the demo log printed 'Mean of empty slice')."""

    def __enter__(self):
        import warnings

        self._cm = warnings.catch_warnings()
        self._cm.__enter__()
        warnings.simplefilter("error", RuntimeWarning)

    def __exit__(self, *exc):
        self._cm.__exit__(*exc)


def test_learn_still_learns_a_tour_log(logs, capsys):
    tour, _ = logs
    assert main(["gaits", "learn", str(tour)]) == 0
    assert "learned 240 of 240 edges" in capsys.readouterr().err


def test_synthesize_says_an_mcap_log_is_not_a_primitives_file(logs, capsys):
    tour, _ = logs
    assert main(["gaits", "synthesize", "--primitives", str(tour)]) == 2
    err = capsys.readouterr().err
    assert "utf-8" not in err
    assert f"--primitives {tour} is an MCAP log" in err
    assert "gaits learn LOG -o primitives.json" in err


def test_the_other_file_arguments_are_checked_the_same_way(logs, reference, capsys):
    tour, _ = logs
    assert main(["gaits", "synthesize", "--primitives", "gaits/published.toml"]) == 2
    assert "is a gait library" in capsys.readouterr().err
    assert main(["gaits", "learn", "gaits/published.toml"]) == 2
    assert "RECORDING gaits/published.toml is a gait library" in capsys.readouterr().err
    assert main(["gaits", "learn", str(tour), "--compare", str(tour)]) == 2
    assert f"--compare {tour} is an MCAP log" in capsys.readouterr().err
    assert main(["gaits", "tour", "--resume", str(reference)]) == 2
    err = capsys.readouterr().err
    assert "--resume" in err and "reference-format primitives table" in err
    assert main(["gaits", "characterize", "--gait-npz", str(tour), "--limbs", "3"]) == 2
    assert f"--gait-npz {tour} is an MCAP log" in capsys.readouterr().err


def test_compare_drop_trial_counts_from_1_and_the_old_flag_still_works(logs, reference, capsys):
    tour, _ = logs

    def compared(*flags):
        assert (
            main(["gaits", "learn", str(tour), "--compare", str(reference), "--json", *flags]) == 0
        )
        out = capsys.readouterr()
        return json.loads(out.out)["provenance"]["compared_with"], out.err

    new, err = compared("--compare-drop-trial", "3")
    assert "deprecated" not in err
    old, err = compared("--compare-drop", "2")
    assert "--compare-drop 2 (counting from 0) is deprecated" in err
    assert "--compare-drop-trial 3" in err
    assert new == {**old, "file": new["file"]}
    everything, _ = compared()
    assert everything != new  # trial 3 was left out
    assert main(["gaits", "learn", str(tour), "--compare", str(reference),
                 "--compare-drop-trial", "5"]) == 2  # fmt: skip
    err = capsys.readouterr().err
    assert "--compare-drop-trial 5" in err and "has trials 1..4" in err


def test_synthesize_drop_trial_counts_from_1_like_learn(reference, tmp_path, capsys):
    out = tmp_path / "lib.toml"
    args = ["gaits", "synthesize", "--primitives", str(reference), "-o", str(out), "--json"]
    assert main([*args, "--drop-trial", "5"]) == 2
    assert "--drop-trial 5" in capsys.readouterr().err


def test_learn_figure_has_a_dy_panel():
    rng = np.random.default_rng(2)
    base = rng.normal(0.0, [0.004, 0.004, 0.05], size=(240, 3))
    trials = [Trial(f"t{k}", base + rng.normal(0, 1e-4, size=base.shape)) for k in range(3)]
    from agents.gaits.learn_figure import learn_figure

    fig = learn_figure(learn(trials))
    titles = [ax.get_title() for ax in fig.axes]
    assert any("dy" in t and "each trial" in t for t in titles), titles
    (ax,) = [ax for ax in fig.axes if ax.get_title().endswith(": dy")]
    assert ax.get_xlabel() == "dy, mean of the other trials (cm)"
    # Its points are each trial's dy against the others' mean (cm): on the diagonal.
    pts = np.vstack([c.get_offsets() for c in ax.collections if len(c.get_offsets())])
    assert len(pts) == 3 * 240
    np.testing.assert_allclose(pts[:, 0], pts[:, 1], atol=0.05)


def test_learn_prints_a_left_out_trial_counting_from_1(tmp_path, capsys):
    """A reference table whose third trial disagrees: printed as trial 3 (its JSON source
    keeps the file's array index, motion_primitives.npz[2])."""
    rng = np.random.default_rng(5)
    base = rng.normal(0.0, [0.4, 0.4, 0.05], size=(240, 3))
    raw = base + rng.normal(0.0, [0.02, 0.02, 0.003], size=(4, 240, 3))
    raw[2] = rng.normal(0.0, [0.4, 0.4, 0.05], size=(240, 3))  # unrelated: disagrees
    path = tmp_path / "motion_primitives.npz"
    np.savez(path, primitives=raw)
    assert main(["gaits", "learn", str(path), "--json"]) == 0
    out = capsys.readouterr()
    assert "trial 3 (motion_primitives.npz[2]): disagrees" in out.err
    assert json.loads(out.out)["trials"][2]["source"] == "motion_primitives.npz[2]"
