"""``terresoro gaits identify``: models from libraries and characterize --json, runs from
characterize --json, MCAP recordings and raw gait runs, the --json document, errors."""

import json

import numpy as np
import pytest
from support import REFERENCE, ROOT

from agents.cli import main
from agents.recorder.log_writer import LogWriter
from common import messages as m
from common import se2

A = [6, 3]
MEANS = {"black_mat": [0.005, 0.005, -0.003], "carpet": [-0.011, -0.014, -0.09]}
T0 = 1_700_000_000.0


def _cycles(surface, n, rng):
    return np.asarray(MEANS[surface]) + rng.normal(0, [0.0005, 0.0005, 0.005], (n, 3))


def _characterized(path, surface, n, rng):
    runs = [
        {
            "source": f"gait_runs/{surface}/gait_A_L.npz",
            "states": A,
            "per_cycle": _cycles(surface, n, rng).tolist(),
        }
    ]
    path.write_text(json.dumps({"runs": runs}))
    return path


def _joined(path, rng):
    runs = [
        {"source": f"x/{s}/gait_A_L.npz", "states": A, "per_cycle": _cycles(s, 20, rng).tolist()}
        for s in ("black_mat", "carpet")
    ]
    path.write_text(json.dumps({"runs": runs}))
    return path


@pytest.fixture
def files(tmp_path):
    rng = np.random.default_rng(7)
    return {
        "mat": _characterized(tmp_path / "mat.json", "black_mat", 40, rng),
        "carpet": _characterized(tmp_path / "carpet.json", "carpet", 40, rng),
        "run": _joined(tmp_path / "run.json", rng),
    }


def _identify(capsys, *args):
    rc = main(["gaits", "identify", *map(str, args)])
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_json_document_and_the_change(files, capsys):
    rc, out, err = _identify(
        capsys,
        files["run"],
        "--models",
        f"black_mat={files['mat']}",
        "--models",
        f"carpet={files['carpet']}",
        "--json",
    )
    assert rc == 0, err
    doc = json.loads(out)
    assert set(doc) == {"cycles", "changes"}
    assert [c["cycle"] for c in doc["cycles"]] == list(range(1, 41))
    assert all(set(c) == {"cycle", "gait", "surface", "p"} for c in doc["cycles"])
    assert doc["cycles"][0]["gait"] == "A" and set(doc["cycles"][0]["p"]) == set(MEANS)
    assert [c["surface"] for c in doc["cycles"][:20]] == ["black_mat"] * 20
    assert doc["changes"] and doc["changes"][0]["from"] == "black_mat"
    assert doc["changes"][0]["to"] == "carpet" and 21 <= doc["changes"][0]["cycle"] <= 23
    assert len(doc["changes"]) == 1
    assert "40 completed cycles" in err


def test_table_output(files, capsys):
    rc, out, _ = _identify(
        capsys,
        files["run"],
        "--models",
        f"black_mat={files['mat']}",
        "--models",
        f"carpet={files['carpet']}",
    )
    assert rc == 0
    assert "changes: cycle 2" in out and "black_mat -> carpet" in out
    assert len([ln for ln in out.splitlines() if ln.strip().startswith(("1 ", "40 "))]) == 2


def test_a_library_as_models(files, tmp_path, capsys):
    lib = tmp_path / "libs.toml"
    body = ['robot = "terresoro3"']
    for s, mean in MEANS.items():
        body += [
            f'[[library]]\nsurface = "{s}"\nname = "{s}"',
            "[[library.gait]]",
            'name = "R"\nrole = "rotation"\nstates = [4, 2, 1]\nperiod = 1.65',
            "motion = [0.0, 0.0, 0.05]",
            "covariance = [[1e-6, 0, 0], [0, 1e-6, 0], [0, 0, 1e-4]]",
            "[[library.gait]]",
            'name = "A"\nrole = "translation"\nstates = [6, 3]',
            f"period = 1.1\nmotion = {mean}",
            "covariance = [[2.5e-7, 0, 0], [0, 2.5e-7, 0], [0, 0, 2.5e-5]]",
        ]
    lib.write_text("\n".join(body) + "\n")
    rc, out, err = _identify(
        capsys,
        files["run"],
        "--models",
        f"black_mat={lib}",
        "--models",
        f"carpet={lib}",
        "--json",
        "--limbs",
        "3",
    )
    assert rc == 0, err
    doc = json.loads(out)
    assert doc["changes"][0]["to"] == "carpet"
    rc, _, err = _identify(
        capsys, files["run"], "--models", f"black_mat={lib}", "--models", f"whiteboard={lib}"
    )
    assert rc == 2 and "no library for surface 'whiteboard'" in err and "carpet" in err


def _mcap(path, rng):
    log = LogWriter(path)
    g, t, cid = np.zeros(3), T0, 0
    log.write("terresoro/r1/pose", m.Pose(x=0.0, y=0.0, theta=0.0, stamp=t).encode(), t)
    for chunk, surface in enumerate(("black_mat", "black_mat", "carpet", "carpet")):
        cid = 10 + chunk
        cmd = m.GaitCommand(gait="A", states=A, cycles=10, command_id=cid, stamp=t)
        log.write("terresoro/r1/gait/command", cmd.encode(), t)
        st = m.GaitStatus(
            gait="A", cycle=0, state=6, done=False, kind="accepted", command_id=cid, stamp=t + 0.01
        )
        log.write("terresoro/r1/gait/status", st.encode(), t + 0.01)
        for k, d in enumerate(_cycles(surface, 10, rng)):
            for j in range(1, 12):  # the camera's poses along the cycle, every 0.1 s
                pj = se2.compose(g, se2.exp(se2.log(d) * (j / 11)))
                tj = t + 0.1 * j
                pose = m.Pose(x=float(pj[0]), y=float(pj[1]), theta=float(pj[2]), stamp=tj)
                log.write("terresoro/r1/pose", pose.encode(), tj)
            t += 1.1
            g = se2.compose(g, d)
            st = m.GaitStatus(
                gait="A", cycle=k + 1, state=3, done=k == 9, kind="cycle", command_id=cid, stamp=t
            )
            log.write("terresoro/r1/gait/status", st.encode(), t + 0.001)
        t += 0.05
        log.write(
            "terresoro/r1/pose",
            m.Pose(x=float(g[0]), y=float(g[1]), theta=float(g[2]), stamp=t).encode(),
            t,
        )
    log.close()
    return path


def test_a_recorded_mcap_run(files, tmp_path, capsys):
    run = _mcap(tmp_path / "run.mcap", np.random.default_rng(8))
    rc, out, err = _identify(
        capsys,
        run,
        "--models",
        f"black_mat={files['mat']}",
        "--models",
        f"carpet={files['carpet']}",
        "--json",
    )
    assert rc == 0, err
    doc = json.loads(out)
    # 4 commands of 10 cycles: the first command's first cycle holds the change of gait
    # (nothing ran these states before it), the later commands' first cycles count
    assert len(doc["cycles"]) == 39
    assert doc["cycles"][0]["gait"] == "A"
    assert [c["to"] for c in doc["changes"]] == ["carpet"]
    assert 20 <= doc["changes"][0]["cycle"] <= 22  # carpet from cycle 20 of the 39


@pytest.mark.parametrize(
    "args, why",
    [
        (["RUN", "--models", "black_mat=MAT"], "at least two surfaces"),
        (["RUN", "--models", "black_mat", "--models", "carpet=C"], "give SURFACE=FILE"),
        (["RUN", "--models", "a=MAT", "--models", "a=C"], "surface 'a' given twice"),
        (["RUN", "--models", "black_mat=MAT", "--models", "carpet=nope.json"], "no such file"),
        (["MAT", "--models", "black_mat=RUN.mcap", "--models", "carpet=C"], "a run, not a model"),
        (["nope.bin", "--models", "black_mat=MAT", "--models", "carpet=C"], "no such file"),
        (["BAD", "--models", "black_mat=MAT", "--models", "carpet=C"], "neither a recorded"),
        (["RUN", "--models", "black_mat=BADJSON", "--models", "carpet=C"], "no 'runs' list"),
        (["RUN", "--models", "black_mat=BAD", "--models", "carpet=C"], "neither a gait library"),
    ],
)
def test_clear_errors(files, tmp_path, capsys, args, why):
    (tmp_path / "RUN.mcap").write_bytes(b"\x89MCAP0\r\n")
    (tmp_path / "BAD").write_text("this is = = not toml\n")
    (tmp_path / "BADJSON").write_text('{"gaits": []}')
    names = {"RUN": files["run"], "MAT": files["mat"], "C": files["carpet"]}

    def fix(a):
        head, eq, tail = a.partition("=")
        t = tail if eq else head
        p = names.get(t) or (tmp_path / t if t in ("RUN.mcap", "BAD", "BADJSON") else t)
        return f"{head}={p}" if eq else str(p)

    rc, _, err = _identify(capsys, *[fix(a) if not a.startswith("--") else a for a in args])
    assert rc == 2 and why in err, err
    assert "terresoro gaits identify: error:" in err.splitlines()[-1]


@pytest.mark.slow
def test_a_raw_gait_run(files, capsys):
    run = REFERENCE / "three_limb/gait_runs/carpet/gait_A_L.npz"
    if not run.is_file():
        pytest.skip(f"reference data not found at {run}")
    rc, out, err = _identify(
        capsys,
        run,
        "--models",
        f"black_mat={files['mat']}",
        "--models",
        f"carpet={files['carpet']}",
        "--json",
        "--limbs",
        "3",
    )
    assert rc == 0, err
    doc = json.loads(out)
    assert len(doc["cycles"]) == 60 and doc["cycles"][0]["gait"] == "A"
    assert sum(c["surface"] == "carpet" for c in doc["cycles"]) >= 55
    rc, _, err = _identify(
        capsys,
        run,
        "--models",
        f"black_mat={files['mat']}",
        "--models",
        f"carpet={files['carpet']}",
    )
    assert rc == 2 and "--limbs 3" in err


@pytest.mark.slow
def test_raw_runs_joined_end_to_end(tmp_path, capsys):
    from agents.gaits.gait_cycles import gait_cycles
    from agents.gaits.identify_join import join_runs, joined_cycles

    runs = REFERENCE / "three_limb/gait_runs"
    mat, carpet = runs / "black_mat/gait_D_L.npz", runs / "carpet/gait_D_L.npz"
    if not mat.is_file():
        pytest.skip(f"reference data not found at {runs}")
    tracking, t, meta = join_runs([(mat, 31, 60), (carpet, 1, 30)])
    joined = tmp_path / "mat-then-carpet.npz"
    np.savez_compressed(joined, tracking=tracking, t=t, meta=json.dumps(meta))
    assert tracking.shape[1] == 42 and np.all(np.diff(t) > 0)
    # the second part continues from the first's last pose, and its cycles are its run's own
    gm, gc = gait_cycles(mat), gait_cycles(carpet)
    parts = joined_cycles(joined)
    np.testing.assert_allclose(parts[0][2], gm.per_cycle[30:60], atol=1e-6)
    np.testing.assert_allclose(parts[1][2], gc.per_cycle[:30], atol=1e-6)
    assert meta["parts"][1]["frames"][0] == meta["parts"][0]["frames"][1]
    models = {}
    for name, g, cycles in (
        ("black_mat", gm, gm.per_cycle[:30]),
        ("carpet", gc, gc.per_cycle[30:]),
    ):
        path = tmp_path / f"{name}.json"
        path.write_text(
            json.dumps({"runs": [{"states": list(g.states), "per_cycle": cycles.tolist()}]})
        )
        models[name] = path
    rc, out, err = _identify(
        capsys,
        joined,
        "--models",
        f"black_mat={models['black_mat']}",
        "--models",
        f"carpet={models['carpet']}",
        "--json",
        "--limbs",
        "3",
        "--start",
        "black_mat",
    )
    assert rc == 0, err
    doc = json.loads(out)
    assert len(doc["cycles"]) == 60 and doc["cycles"][0]["gait"] == "D"
    assert [c["to"] for c in doc["changes"]][-1] == "carpet"
    assert 31 <= doc["changes"][-1]["cycle"] <= 36


def test_a_library_file_gives_its_drift_prior(tmp_path):
    """A library's ``[identification]`` table reaches the filter through --models (the
    simulator's four-limb library says its surfaces do not drift); a file without one
    leaves the filter's defaults."""
    from agents.gaits.identify import load_models

    shipped = ROOT / "gaits" / "terresoro4_surfaces.toml"
    models = load_models([("default", shipped), ("slippery", shipped)])
    assert set(models.priors) == {"default", "slippery"}
    assert tuple(models.priors["slippery"]["drift_std"]) == (0.0, 0.0, 0.0)
    plain = tmp_path / "plain.toml"
    plain.write_text(
        'robot = "terresoro3"\n[[library]]\nsurface = "default"\nname = "d"\n'
        '[[library.gait]]\nname = "R"\nrole = "rotation"\nstates = [4, 2, 1]\nperiod = 1.0\n'
        "motion = [0.0, 0.0, 0.05]\ncovariance = [[1e-6, 0, 0], [0, 1e-6, 0], [0, 0, 1e-4]]\n"
        '[[library.gait]]\nname = "A"\nrole = "translation"\nstates = [6, 3]\nperiod = 1.0\n'
        "motion = [0.01, 0.0, 0.0]\ncovariance = [[1e-6, 0, 0], [0, 1e-6, 0], [0, 0, 1e-4]]\n"
    )
    assert load_models([("default", plain)]).priors == {}
