"""The cold start: how long the solver takes to compile into an empty kernel cache, and which
kernels the time goes to (numba's compile events: inclusive, and exclusive of the kernels each
one calls). One solve of C* on the paper's scene triggers every kernel a solve needs.

    python benchmarks/compile_time.py [TOP]    # prints JSON; TOP kernels (default 12)
"""
from __future__ import annotations

import json
import os
import sys
import tempfile
import time
from collections import defaultdict

# an empty cache of its own, set before granforce picks its cache directory on import
os.environ["NUMBA_CACHE_DIR"] = tempfile.mkdtemp(prefix="granforce-cold-")

from numba.core import event  # noqa: E402


class CompileTimes(event.Listener):
    def __init__(self):
        self.stack: list = []
        self.inclusive: dict = defaultdict(float)
        self.exclusive: dict = defaultdict(float)

    def on_start(self, ev):
        dispatcher = ev.data.get("dispatcher")
        self.stack.append([getattr(dispatcher, "py_func", dispatcher).__qualname__, time.perf_counter(), 0.0])

    def on_end(self, ev):
        name, start, children = self.stack.pop()
        took = time.perf_counter() - start
        self.inclusive[name] += took
        self.exclusive[name] += took - children
        if self.stack:
            self.stack[-1][2] += took


def main(top: int = 12) -> None:
    times = CompileTimes()
    event.register("numba:compile", times)
    start = time.perf_counter()
    import granforce

    granforce.solve(granforce.paper_scene(), "C*")
    total = time.perf_counter() - start
    ranked = sorted(times.exclusive, key=times.exclusive.get, reverse=True)[:top]
    json.dump({"cold_solve_s": round(total, 1),
               "kernels": {k: {"exclusive_s": round(times.exclusive[k], 1), "inclusive_s": round(times.inclusive[k], 1)}
                           for k in ranked}}, sys.stdout, indent=1)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 12)
