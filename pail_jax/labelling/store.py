"""``labels.jsonl``: every answer, appended (flushed and synced) the moment it is given."""

import datetime
import json
import os
import pathlib
import threading

# choice -> (label: P[right segment preferred], answered); "skip" leaves the query unanswered,
# as the B-Pref teacher's skip does (it counts against the budget but trains nothing).
CHOICES: dict[str, tuple[float, bool]] = {
    "left": (0.0, True),
    "right": (1.0, True),
    "equal": (0.5, True),
    "skip": (0.0, False),
}


class LabelStore:
    """The answers of one run: ``path`` (JSON lines ``{"id", "seed", "query", "digest",
    "choice", "label", "answered", "time"}``), read back by ``answers()``."""

    def __init__(self, path: str | os.PathLike):
        self.path = pathlib.Path(path)
        self._lock = threading.Lock()

    def answers(self) -> dict[str, dict]:
        """``id -> record`` of every answer in the file (the last one of an id, should a hand-
        edited file repeat it); a torn last line (a process killed while writing) is dropped."""
        out: dict[str, dict] = {}
        if not self.path.exists():
            return out
        for line in self.path.read_text().splitlines():
            try:
                record = json.loads(line)
            except json.JSONDecodeError:
                continue
            if isinstance(record, dict) and record.get("choice") in CHOICES and "id" in record:
                out[record["id"]] = record
        return out

    def append(self, record: dict) -> dict:
        """Write ``record`` (its ``label`` and ``answered`` from its ``choice``, a time stamp
        added) as one line, on disk before this returns; returns what was written."""
        label, answered = CHOICES[record["choice"]]
        full = {
            **record,
            "label": label,
            "answered": answered,
            "time": datetime.datetime.now().isoformat(timespec="seconds"),
        }
        with self._lock:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            with self.path.open("a") as f:
                f.write(json.dumps(full) + "\n")
                f.flush()
                os.fsync(f.fileno())
        return full
