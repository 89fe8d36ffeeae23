"""Re-record the reference logs of process replay: ``python tests/reference_logs/update.py``.

Run it after a deliberate change of the host's behaviour (controller, host cycle, DBC): it records each
reference scenario with the whole bench in lockstep and checks that the new log replays into the current host
identically, so the CI test (``tests/bench/test_replay.py``) compares future changes against it. Commit the
new ``.mcap`` files with the change that explains them.
"""

from __future__ import annotations

import sys
from pathlib import Path

from bench.cli import main

HERE = Path(__file__).resolve().parent
REFERENCES = {"stand": ["--duration", "0.4", "--seed", "1"]}  # short: each log stays well under 1 MB


def update() -> int:
    for scenario, options in REFERENCES.items():
        out = HERE / f"{scenario}.mcap"
        if main(["run", scenario, *options, "--out", str(out), "--quiet"]) != 0:
            print(f"{scenario}: the run failed; {out} is not a reference", file=sys.stderr)
            return 1
        if main(["replay", str(out), "--into", "host"]) != 0:
            print(f"{scenario}: the new log does not replay identically (is the host deterministic?)", file=sys.stderr)
            return 1
        print(f"{out}: {out.stat().st_size / 1e6:.2f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(update())
