"""The labelling page: ``http.server`` on 127.0.0.1, in a thread beside the training loop.

``GET /`` is the page (``page.html``); ``GET /api/round`` the open round as JSON (``{"status":
"waiting"}`` between rounds; a pair is ``ready`` once its clips are rendered);
``GET /clip/<pair id>-<side>.jpg`` a clip; ``POST /api/label`` with ``{"id": ..., "choice":
"left" | "right" | "equal" | "skip"}`` answers one pair. A malformed body (400), a pair not
in the open round (404) and a second answer to a pair, or an answer with no round open (409),
get one sentence (``{"error": ...}``) and change nothing.
"""

import http.server
import json
import pathlib
import threading
from collections.abc import Callable

from pail_jax.labelling.store import CHOICES, LabelStore

PAGE = pathlib.Path(__file__).with_name("page.html")
MAX_BODY = 4096


class PortTaken(ValueError):
    """The page's port is in use (or not allowed)."""


def check_port(port: int, host: str = "127.0.0.1") -> None:
    """Raise ``PortTaken`` (one sentence) now if the page could not listen on ``port``, so a
    run can refuse before it writes or compiles anything (port 0 always works)."""
    import socket

    with socket.socket() as sock:
        try:
            sock.bind((host, port))
        except OSError as e:
            raise PortTaken(
                f"the labelling page cannot listen on {host}:{port} ({e.strerror}): is another "
                "run's page there? Choose another --port (0: any free one)"
            ) from e


class LabelServer:
    """Serves one round at a time (``open_round``, then ``wait_round``) at ``url``; ``port=0``
    takes a free port. ``close()`` stops it."""

    def __init__(self, port: int = 8765, host: str = "127.0.0.1"):
        self._cond = threading.Condition()
        self._round: dict | None = None
        self._choices: dict[str, str] = {}
        self._store: LabelStore | None = None
        self._assets: dict[str, bytes] = {}
        self._closed = False
        server = self

        class Handler(http.server.BaseHTTPRequestHandler):
            def log_message(self, *args):  # quiet: the training loop owns the terminal
                pass

            def _send(self, code: int, body: bytes, kind: str = "application/json") -> None:
                self.send_response(code)
                self.send_header("Content-Type", kind)
                self.send_header("Content-Length", str(len(body)))
                self.send_header("Cache-Control", "no-store")
                self.end_headers()
                self.wfile.write(body)

            def _json(self, code: int, obj: dict) -> None:
                self._send(code, json.dumps(obj).encode())

            def do_GET(self):
                if self.path in ("/", "/index.html"):
                    self._send(200, PAGE.read_bytes(), "text/html; charset=utf-8")
                elif self.path == "/api/round":
                    self._json(200, server.round_json())
                elif (clip := server.asset(self.path)) is not None:
                    self._send(200, clip, "image/jpeg")
                else:
                    self._json(404, {"error": f"no page {self.path}"})

            def do_POST(self):
                if self.path != "/api/label":
                    self._json(404, {"error": f"no page {self.path}"})
                    return
                try:
                    size = int(self.headers.get("Content-Length", "0"))
                except ValueError:
                    size = -1
                if not 0 < size <= MAX_BODY:
                    self._json(400, {"error": f"the body must be 1 to {MAX_BODY} bytes of JSON"})
                    return
                try:
                    body = json.loads(self.rfile.read(size))
                except (json.JSONDecodeError, UnicodeDecodeError):
                    body = None
                code, answer = server.answer(body)
                self._json(code, answer)

        check_port(port, host)
        self._http = http.server.ThreadingHTTPServer((host, port), Handler)
        self._http.daemon_threads = True
        self.host, self.port = host, self._http.server_address[1]
        self.url = f"http://{host}:{self.port}/"
        self._thread = threading.Thread(target=self._http.serve_forever, daemon=True)
        self._thread.start()

    def asset(self, path: str) -> bytes | None:
        """A rendered clip of the open round (``GET /clip/...``), if there is one."""
        with self._cond:
            return self._assets.get(path)

    def round_json(self) -> dict:
        """What ``GET /api/round`` answers."""
        with self._cond:
            if self._round is None:
                return {"status": "waiting"}
            pairs = [
                {k: v for k, v in p.items() if k != "digest"}
                | {"choice": self._choices.get(p["id"]), "ready": self._ready(p)}
                for p in self._round["pairs"]
            ]
            return {
                "status": "labelling",
                "round": self._round["round"],
                "scene": self._round["scene"],
                "total": len(pairs),
                "answered": len(self._choices),
                "pairs": pairs,
            }

    def answer(self, body) -> tuple[int, dict]:
        """Validate and record one answer; ``(HTTP status, JSON reply)``."""
        if (
            not isinstance(body, dict)
            or not isinstance(body.get("id"), str)
            or not isinstance(body.get("choice"), str)
        ):
            return 400, {"error": 'the body must be {"id": "<pair id>", "choice": "<choice>"}'}
        pair_id, choice = body["id"], body["choice"]
        if choice not in CHOICES:
            return 400, {"error": f"choice must be one of {', '.join(CHOICES)}, got {choice!r}"}
        with self._cond:
            if self._round is None:
                return 409, {"error": "no query round is open"}
            pair = self._round["by_id"].get(pair_id)
            if pair is None:
                return 404, {"error": f"no pair {pair_id!r} in query round {self._round['round']}"}
            if pair_id in self._choices:
                return 409, {
                    "error": f"pair {pair_id!r} is already answered ({self._choices[pair_id]})"
                }
            self._store.append(
                {k: pair[k] for k in ("id", "seed", "query", "digest")} | {"choice": choice}
            )
            self._choices[pair_id] = choice
            self._cond.notify_all()
            return 200, {"answered": len(self._choices), "total": len(self._round["pairs"])}

    def open_round(
        self,
        number: int,
        view,
        given: dict[str, str],
        store: LabelStore,
        assets: dict[str, bytes] | None = None,
    ) -> None:
        """Serve ``view`` (a ``RoundView``) as round ``number``; ``given`` (``id -> choice``)
        are answered already (not asked again); new answers go to ``store``; ``assets`` (URL
        -> JPEG) are the clips rendered so far (``add_assets`` the others)."""
        with self._cond:
            self._assets = dict(assets or {})
            self._round = {
                "round": number,
                "scene": view.scene,
                "pairs": view.pairs,
                "by_id": {p["id"]: p for p in view.pairs},
            }
            self._choices = dict(given)
            self._store = store
            self._cond.notify_all()

    def add_assets(self, assets: dict[str, bytes]) -> None:
        """More rendered clips of the open round."""
        with self._cond:
            self._assets.update(assets)

    def _ready(self, pair: dict) -> bool:
        return all(
            pair[side].get("sprite", "") in self._assets or "sprite" not in pair[side]
            for side in ("left", "right")
            if side in pair
        )

    def wait_round(self, stop: Callable[[], bool], poll_s: float = 0.2) -> dict[str, str] | None:
        """Block until every pair of the open round is answered, then close the round and
        return ``id -> choice``; ``None`` (the round left open) once ``stop()`` is true."""
        with self._cond:
            while len(self._choices) < len(self._round["pairs"]):
                if stop() or self._closed:
                    return None
                self._cond.wait(poll_s)
            choices, self._round = self._choices, None
            return choices

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()
        self._http.shutdown()
        self._http.server_close()
