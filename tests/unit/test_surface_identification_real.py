"""Surface identification on the real three-limb runs, spliced across surfaces
(agents/gaits/identify_splice.py; the numbers of docs/surfaces.md, "Identification")."""

import pytest
from support import REFERENCE

from agents.gaits.identify_splice import load_runs, splices, summary, unspliced

THREE = REFERENCE / "three_limb"
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def results():
    if not (THREE / "gait_runs").is_dir():
        pytest.skip(f"reference data not found at {THREE} (set TERRESORO_REFERENCE)")
    runs = load_runs(THREE)
    return summary(splices(runs), unspliced(runs))


@pytest.mark.parametrize("kind", ["drift", "library"])
def test_mat_carpet_every_change_detected_within_five_cycles(results, kind):
    mc = results[kind]["pairs"]["carpet/mat"]
    assert mc["changes"] == 8  # 2 gaits x 2 orders x 2 halves
    assert mc["detected"] == mc["changes"], mc
    assert mc["median_delay"] <= 5, mc


@pytest.mark.parametrize("kind", ["drift", "library"])
def test_false_switches_at_most_two_per_hundred_cycles(results, kind):
    d = results[kind]
    assert d["unspliced_cycles"] == 360
    assert d["false_switches_per_100"] <= 2.0, d


def test_the_drift_matters_and_composed_models_misidentify(results):
    drift, fixed = results["drift"], results["fixed"]
    assert drift["false_switches_per_100"] < fixed["false_switches_per_100"]
    assert drift["wrong_cycles_pct"] < fixed["wrong_cycles_pct"]
    lib, lib_fixed = results["library"], results["library_fixed"]
    assert lib["false_switches_per_100"] < lib_fixed["false_switches_per_100"]
    assert lib["wrong_cycles_pct"] < lib_fixed["wrong_cycles_pct"]
    comp = results["composed_fixed"]
    assert comp["wrong_cycles_pct"] > 2 * drift["wrong_cycles_pct"]
    assert comp["pairs"]["carpet/mat"]["detected"] < 8


def _missed(kind_result) -> int:
    return sum(d is None for r in kind_result["pairs"].values() for d in r["delays"])


def test_the_widening_constant_is_the_measured_composition_error():
    from agents.gaits.gait_cycles import gait_cycles
    from agents.gaits.identify_composed import (
        COMPOSED_SCALE,
        composition_error,
        composition_scale,
    )
    from agents.gaits.identify_splice import GAITS, primitives

    if not (THREE / "gait_runs").is_dir():
        pytest.skip(f"reference data not found at {THREE} (set TERRESORO_REFERENCE)")
    errs = []
    for f in sorted((THREE / "gait_runs").glob("*/gait_*_L.npz")):
        run = gait_cycles(f)
        errs.append(composition_error(run, primitives(run.surface)))
    ad = [e for e in errs if e.gait in GAITS]
    rest = [e for e in errs if e.gait not in GAITS]
    assert len(ad) == 6 and len(rest) == 6
    assert composition_scale(ad) == pytest.approx(COMPOSED_SCALE, abs=0.05)
    # the runs not used for the scale: composed models understate their error there too
    assert composition_scale(rest) > 2.0


def test_widening_composed_models_does_not_make_them_identify(results):
    comp, wide, mix = results["composed"], results["widened"], results["widened_own"]
    # every composed model widened alike: no change found that was missed before
    assert _missed(wide) >= _missed(comp)
    assert wide["wrong_cycles_pct"] >= comp["wrong_cycles_pct"]
    # the shipped library's mix (the others widened, the own kept): the narrow own model
    # wins whatever the floor, so the widening of role 'other' alone is not shipped
    assert mix["wrong_cycles_pct"] > 1.5 * comp["wrong_cycles_pct"]
    # characterized models are the cure
    assert _missed(results["drift"]) < _missed(comp) / 2
    assert results["drift"]["wrong_cycles_pct"] < comp["wrong_cycles_pct"] / 2
