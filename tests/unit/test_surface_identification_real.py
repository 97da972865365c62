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
