"""Make ``supervisor_run.mcap``: a recorded closed-loop run for the offline replay test.

Runs ``terresoro demo`` (world1, seed 0, 20x) with the default configuration, then keeps
the planner's inputs (pose, gait/status, estop, world, goal, events) and outputs (plan,
gait/command, supervisor/status) of its log, exactly as recorded, and stores the planner
and supervisor settings the run used in its metadata (``terresoro.recorder``).

    .venv/bin/python tests/data/make_supervisor_run.py
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
KEEP = {
    "pose",
    "gait/status",
    "estop",
    "world",
    "goal",
    "events",
    "plan",
    "gait/command",
    "supervisor/status",
}


def main() -> int:
    sys.path.insert(0, str(ROOT))
    from agents.recorder.log_reader import read_messages
    from agents.recorder.log_writer import LogWriter
    from common.config import load_config

    cfg = load_config(None, [])
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run(
            [sys.executable, "-m", "agents.cli", "demo", "--world", "world1", "--seed", "0",
             "--out", tmp, "--quiet"],
            cwd=ROOT, check=True,
        )  # fmt: skip
        (src,) = Path(tmp).glob("*/run.mcap")
        out = HERE / "supervisor_run.mcap"
        log = LogWriter(
            out,
            metadata={
                "world": "world1",
                "planner": json.dumps(dataclasses.asdict(cfg.planner)),
                "supervisor": json.dumps(dataclasses.asdict(cfg.supervisor)),
                "made_by": "tests/data/make_supervisor_run.py",
            },
        )
        n = 0
        for m in read_messages(src):
            if m.key.split("/", 2)[2] in KEEP:
                log.write(m.key, m.payload, m.log_time)
                n += 1
        log.close()
    print(f"wrote {out} ({n} messages, {out.stat().st_size} bytes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
