"""``make demo`` installs without setuptools' editable-install information block (checked by
hand with pip 26.3 and setuptools 84 in a throwaway venv: the block is a warning whose text
starts "Editable installation", which PYTHONWARNINGS silences in the build backend)."""

import shutil
import subprocess

import pytest
from support import ROOT


@pytest.mark.skipif(shutil.which("make") is None, reason="make is not installed")
def test_every_editable_install_silences_the_information_block(tmp_path):
    out = subprocess.run(
        ["make", "-n", "-B", "VENV=" + str(tmp_path / "v"), str(tmp_path / "v" / ".installed"),
         str(tmp_path / "v" / ".installed-test")],
        cwd=ROOT, capture_output=True, text=True, timeout=30,
    )  # fmt: skip
    installs = [x for x in out.stdout.splitlines() if " install " in x and " -e " in x]
    assert len(installs) == 2, out.stdout + out.stderr
    assert all('PYTHONWARNINGS="ignore:Editable installation"' in x for x in installs)
