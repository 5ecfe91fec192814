"""The runs of a study as JSON lines: one record per finished run, appended and fsynced as it finishes, so that an
interrupted study resumes where it stopped (a run already in the file is not repeated). Shared by
convergence_study.py and cathode_limit.py."""
import json
import os
import sys
import threading
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path


class RunLog:
    def __init__(self, path: Path):
        self.path = Path(path)
        self.runs = {}
        self._lock = threading.Lock()
        if self.path.exists():
            for line in self.path.read_text().splitlines():
                if line.strip():
                    rec = json.loads(line)
                    self.runs[rec["key"]] = rec

    def __contains__(self, key):
        return key in self.runs

    def add(self, rec, message=""):
        """Appends one finished run (a dict with a "key") and makes it durable before it counts as done."""
        with self._lock:
            with open(self.path, "a") as f:
                f.write(json.dumps(rec) + "\n")
                f.flush()
                os.fsync(f.fileno())
            self.runs[rec["key"]] = rec
            print(f"done {rec['key']}{message}", file=sys.stderr, flush=True)


def run_all(items, one, jobs):
    """one(item) for every item on `jobs` threads (each run is a subprocess); the first failure is raised."""
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        for f in [pool.submit(one, item) for item in items]:
            f.result()
