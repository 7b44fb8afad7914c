"""Preference labels from a person: a local page on 127.0.0.1, a label file that keeps every
answer as it is given, and the labellers the runner's host-side query rounds call.

- ``HumanLabeller``: serves each round's pairs (``LabelServer``), waits for the answers and
  returns them; answers already in ``labels.jsonl`` (a run killed mid-round and resumed) are not
  asked again.
- ``FileLabeller``: answers from an earlier run's ``labels.jsonl`` (``--labels FILE``), so a
  human-labelled run can be rerun without the person.
- ``LabelStore``: ``labels.jsonl``, one JSON line per answer, flushed and synced as written.

The page is the standard library's ``http.server`` and one HTML file: the round is a JSON
document and an answer a POST, one person on one machine, so a framework would add a dependency
and nothing else. Every seed of a program is labelled on its own (seed by seed, each seed's
pairs differ); a person usually labels a run of one seed.
"""

from pail_jax.labelling.labellers import FileLabeller, HumanLabeller, RoundView, round_view
from pail_jax.labelling.server import LabelServer
from pail_jax.labelling.store import CHOICES, LabelStore

__all__ = [
    "CHOICES",
    "FileLabeller",
    "HumanLabeller",
    "LabelServer",
    "LabelStore",
    "RoundView",
    "round_view",
]
