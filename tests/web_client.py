"""A `clapview web serve` server on a thread of the test process (real uvicorn, real
sockets, on a port of its own), and a participant that completes a session through its
API as the page does: shared by tests/test_web_server.py and benchmarks/bench_web.py."""

import http.client
import io
import json
import random
import socket
import threading
import time

from clapview.web import connections


class Server:
    """create_app's application on uvicorn, on a loopback socket bound here (port 0: no
    other process can take it between choosing and binding)."""

    def __init__(self, site, database, secret="s3cret", body_timeout_s=1.0,
                 head_timeout_s=connections.HEAD_TIMEOUT_S, workers=connections.WORKERS):
        import uvicorn

        from clapview.web import server

        self.log = io.StringIO()
        app = server.create_app(site, database, secret, self.log, body_timeout_s,
                                workers=workers)
        self.socket = socket.socket()
        self.socket.bind(("127.0.0.1", 0))
        self.port = self.socket.getsockname()[1]
        self.uvicorn = uvicorn.Server(connections.config(app, head_timeout_s))
        self.thread = threading.Thread(target=self.uvicorn.run,
                                       kwargs={"sockets": [self.socket]}, daemon=True)
        self.thread.start()
        deadline = time.monotonic() + 30
        while not self.uvicorn.started:
            if time.monotonic() > deadline:
                raise RuntimeError("the server did not start")
            time.sleep(0.02)

    def stop(self):
        self.uvicorn.should_exit = True
        self.thread.join(timeout=30)
        self.socket.close()

    def request(self, method, path, body=None, token=None, headers=None, raw=None):
        """(status, parsed JSON or text, headers) of one request on its own connection."""
        connection = http.client.HTTPConnection("127.0.0.1", self.port, timeout=60)
        try:
            sent = {"Content-Type": "application/json"}
            if token is not None:
                sent["Authorization"] = f"Bearer {token}"
            sent.update(headers or {})
            data = raw if raw is not None else (None if body is None else
                                                json.dumps(body).encode())
            connection.request(method, path, body=data, headers=sent)
            response = connection.getresponse()
            text = response.read().decode("utf-8", errors="replace")
            try:
                parsed = json.loads(text)
            except ValueError:
                parsed = text
            return response.status, parsed, dict(response.getheaders())
        finally:
            connection.close()

    def post(self, kind, body, token=None, **more):
        return self.request("POST", f"/api/{kind}", body, token, **more)


def encode_intervals(intervals_us, deflate=True):
    """Intervals (whole microseconds) as the page sends them (page.js's encodeIntervals):
    less their median, zigzag-coded LEB128 varints, deflated, in base64."""
    import base64
    import zlib

    base = sorted(intervals_us)[len(intervals_us) // 2] if intervals_us else 0
    packed = bytearray()
    for interval in intervals_us:
        delta = interval - base
        value = 2 * delta if delta >= 0 else -2 * delta - 1
        while value >= 128:
            packed.append(128 + value % 128)
            value //= 128
        packed.append(value)
    packed = zlib.compress(bytes(packed)) if deflate else bytes(packed)
    return {"base_us": base, "deflate": deflate, "deltas": base64.b64encode(packed).decode()}


def presentation(trial, frames=12, hidden=False, refresh_hz=60.0):
    intervals = [round(1e6 / refresh_hz)] * (frames - 1)
    if frames > 3:
        intervals[2] = round(2.5 * 1e6 / refresh_hz)  # one frame dropped, by PsychoPy's rule
    return {"trial": trial, "frames": frames, "intervals": encode_intervals(intervals),
            "dropped_frames": 1 if frames > 3 else 0,
            "width": 640, "height": 512, "device_pixel_ratio": 1.0, "hidden": hidden}


def screen(refresh_hz=60.0, width=1280):
    """The screen as the page measures it before its first presentation."""
    return {"refresh_hz": refresh_hz, "width": width, "height": 1024,
            "device_pixel_ratio": 1.0, "fullscreen": False, "user_agent": "clapview tests"}


def sheet_of(seed, trial):
    rng = random.Random(seed * 1000 + trial)
    return {str(item): rng.choice([-2, -1, 0, 1, 2]) for item in range(1, 20)}


def complete(server, participant, seed, latencies=None, stop_after_sheets=None, token=None,
             lang="en"):
    """Go through a session as the page does, step by step; returns (token, last state).
    `stop_after_sheets`: leave after that many sheets (the page closed); `lang`: the page's
    language (None: a page that sends none)."""
    def timed(kind, body, token=None):
        start = time.perf_counter()
        status, reply, _ = server.post(kind, body, token)
        if latencies is not None:
            latencies.append(time.perf_counter() - start)
        assert status == 200, (kind, status, reply)
        return reply

    state = timed("start", {"participant": participant} | ({"token": token} if token else {})
                  | ({"lang": lang} if lang else {}))
    token = state["token"]
    state = timed("screen", screen(), token)
    sheets = 0
    while True:
        step = state["step"]
        if step["kind"] == "record":
            value = {"age": "22", "sex": "other"}[step["field"]]
            state = timed("record", {"field": step["field"], "value": value}, token)
        elif step["kind"] == "present":
            state = timed("presentation", presentation(step["trial"]), token)
        elif step["kind"] == "rate":
            if stop_after_sheets is not None and sheets == stop_after_sheets:
                return token, state
            state = timed("sheet", {"trial": step["trial"],
                                    "answers": sheet_of(seed, step["trial"])}, token)
            sheets += 1
        elif step["kind"] == "break":
            state = timed("break", {"trial": step["trial"]}, token)
        elif step["kind"] == "revise":
            trials = [t[0] for t in state["plan"]["trials"]]
            revised = {str(t): sheet_of(seed + 7, t) for t in trials}
            state = timed("revision", {"sheets": revised}, token)
        else:
            state = timed("finish", {}, token)
            return token, state


def jatos_result_size(protocol_name, hz, quantum_us=5, jitter_us=20, missed=0.005, seed=1):
    """A whole session's JATOS result data of `protocol_name` at `hz` as the page writes it
    (tests/js/result_size.mjs: page.js's own encoding, run by Node.js): its bytes, those of
    the same data with the intervals as a JSON list of milliseconds (the page before), and
    without deflate (a browser without CompressionStream), and two presentations' intervals
    and encodings. None where Node.js is not installed."""
    import shutil
    import subprocess
    import tempfile
    from pathlib import Path

    from clapview.experiment import protocol as protocols
    from clapview.web.jatos import RECORD_FORMAT

    node = shutil.which("node") or shutil.which("nodejs")
    if node is None:
        return None
    proto = protocols.load(protocol_name)
    plan = protocols.plan(proto, seed)
    spec = {"protocol": proto.name, "source": proto.source, "hz": hz, "seed": seed,
            "presentations": len(plan.trials), "duration_s": proto.presentation_s,
            "drop_threshold": proto.drop_threshold, "quantum_us": quantum_us,
            "jitter_us": jitter_us, "missed": missed, "record_format": RECORD_FORMAT,
            "plan": {"trials": [[t.index, t.magnitude, t.condition] for t in plan.trials],
                     "quad": list(plan.quad)}}
    root = Path(__file__).parents[1]
    with tempfile.NamedTemporaryFile("w", suffix=".json") as stream:
        json.dump(spec, stream)
        stream.flush()
        done = subprocess.run([node, str(root / "tests" / "js" / "result_size.mjs"),
                               str(root / "clapview" / "web" / "static"), stream.name],
                              capture_output=True, text=True, timeout=600, check=True)
    return json.loads(done.stdout)
