"""docs/surface_eval_paired.py: surface-eval runs compared seed by seed."""

import importlib.util
import json

from support import ROOT

spec = importlib.util.spec_from_file_location("sep", ROOT / "docs/surface_eval_paired.py")
sep = importlib.util.module_from_spec(spec)
spec.loader.exec_module(sep)


def test_sign_test():
    assert sep.sign_test(0, 0) == 1.0
    assert sep.sign_test(5, 10) == 1.0
    assert abs(sep.sign_test(10, 10) - 2 / 2**10) < 1e-12
    assert sep.sign_test(0, 10) == sep.sign_test(10, 10)


def _write(path, cells):
    with open(path, "w") as f:
        for (world, noise, arm), runs in cells.items():
            for seed, cycles in runs.items():
                f.write(json.dumps({"world": world, "noise": noise, "arm": arm, "seed": seed,
                                    "success": cycles is not None, "cycles": cycles or 500}) + "\n")  # fmt: skip


def test_two_files_and_two_arms(tmp_path, capsys):
    before, after = tmp_path / "b.jsonl", tmp_path / "a.jsonl"
    _write(before, {("strip3", 1.0, "truth"): {s: 150 + s for s in range(10)}})
    # faster in 9 seeds, the same in none, slower in one; a failed run is left out
    runs = {s: 80 + s for s in range(9)}
    runs[9] = 200
    _write(after, {("strip3", 1.0, "truth"): runs})
    assert sep.main([str(before), str(after)]) == 0
    line = capsys.readouterr().out.strip()
    assert "strip3" in line and "faster in  9 of 10" in line and "p = 0.021" in line
    both = tmp_path / "both.jsonl"
    _write(
        both,
        {("w", 2.0, "aware"): {0: 10, 1: None, 2: 30}, ("w", 2.0, "truth"): {0: 12, 1: 5, 2: 29}},
    )
    assert sep.main([str(both), "--arms", "aware:truth"]) == 0
    out = capsys.readouterr().out
    assert "truth -> aware" in out and "faster in  1 of  2" in out
