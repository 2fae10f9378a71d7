"""runs/timing.json from the stage times `make reproduce` records (lines 'STAGE START END',
seconds since the epoch): each stage's wall time, the slowest first, and the whole run.

    python benchmarks/stage_times.py runs/.stage_times > runs/timing.json
"""
from __future__ import annotations

import json
import os
import platform
import sys


def main(path: str) -> None:
    rows = []
    with open(path) as fh:
        for line in fh:
            stage, start, end = line.split()
            rows.append((stage, float(start), float(end)))
    stages = {stage: round(end - start, 1) for stage, start, end in rows}
    total = max(e for _, _, e in rows) - min(s for _, s, _ in rows)
    json.dump({
        "seconds": round(total, 1),
        "stages": stages,
        "slowest": sorted(stages, key=stages.get, reverse=True)[:3],
        "machine": f"{platform.machine()} {os.cpu_count()} cores",
        "numba_cache": os.environ.get("NUMBA_CACHE_DIR", "~/.cache/granforce/numba (default)"),
    }, sys.stdout, indent=1)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main(sys.argv[1])
