"""The console's web server (aiohttp, in its own thread): the page, its WebSocket, the API.

No rclpy here: it reads the :class:`~.hub.ConsoleHub` and hands controls to it.

    GET  /                      the fleet page when more than one bench is found, else the
                                bench view
    GET  /bench?bench=/ns       the bench view (static/index.html; assets under /static/)
    GET  /fleet                 the fleet page (static/fleet.html): a tile per bench
    GET  /ws                    WebSocket: 'hello', then 'rows' (new samples, at most 20
                                frames/s) and 'state' (readouts, health, ..., twice a second);
                                send {"type": "bench", "bench": "/ns"} to watch another bench
    GET  /ws?view=fleet         WebSocket for the fleet page: 'hello', then 'fleet' frames:
                                each bench's new sparkline points, thinned ({"/ns": [[t, T],
                                ...]}), a frame every FLEET_PERIOD_S (when there is news),
                                and every bench's summary ("benches") every SUMMARY_PERIOD_S
    GET  /api/benches           {"benches": [...], "token_required": bool}
    GET  /api/fleet             {"benches": [{"namespace", "state": "live"|"lost",
                                "temperature_degC", "setpoint_degC", "region", "tripped",
                                "host", ...}, ...]} (console/fleet.py)
    GET  /api/state?bench=/ns   the state the page shows
    GET  /api/rows?bench=/ns&after=SEQ   {"rows": [[t, T, r, u, region, received, applied], ...],
                                "seq"}
    POST /api/setpoint          {"bench", "value"}           -> {"ok", "message"}
    POST /api/parameters        {"bench", "parameters": {form, kp, ki}}
    POST /api/reset_trip        {"bench"}
    POST /api/record            {"bench", "on": true|false}
    POST /api/profile           {"bench"|"benches", "steps": [{"time_s", "setpoint_degC"}, ...],
                                "end_s"}: refused whole, with each bench's reasons, when a
                                bench of the group cannot run it (console/instructor.py)
    POST /api/heater_off        {"bench"|"benches", "hold": true|false}: the driver's
                                ~/hold_heater_off (0 V held until released)
    GET  /api/run.mcap?bench=/ns | /api/run.csv?bench=/ns   the bench's last console
                                recording: its MCAP file (or the bag zipped), or a CSV of its
                                samples (console/run_export.py)

Every control takes ``"bench": "/ns"`` or ``"benches": [...]`` / ``"all"`` (a group: the
answer then has each bench's {"ok", "message"} under "results").
    GET  /runs/<run>/closed_loop.png | metrics.json   the last run's figure and metrics

A control needs ``Content-Type: application/json``, an ``Origin`` (if any) equal to this
console's, the token when one is required (``Authorization: Bearer ...``: the instructor's
for any bench, a student's for that student's bench only, console/access.py), and room in
the client's rate limit; otherwise 415, 403, 401 or 429 with {"ok": false, "error"}.
"""

from __future__ import annotations

import asyncio
import json
import math
import threading
from pathlib import Path

from aiohttp import WSMsgType, web

from pt326_control.console.access import AccessPolicy
from pt326_control.console.controls import (
    ControlError,
    parse_hold,
    parse_parameters,
    parse_record,
    parse_setpoint,
)
from pt326_control.console.fleet import FLEET_PERIOD_S, SUMMARY_PERIOD_S
from pt326_control.console.hub import ConsoleHub
from pt326_control.console.instructor import group_problems, parse_profile, selected_benches
from pt326_control.console.rate_limit import RateLimiter
from pt326_control.console.run_export import bag_csv, mcap_download
from pt326_control.console.runs import run_file

STATIC_DIR = Path(__file__).resolve().parent / "static"
ROW_FRAME_S, STATE_PERIOD_S, CONTROL_TIMEOUT_S = 0.05, 0.5, 10.0
PARSERS = {"setpoint": parse_setpoint, "parameters": parse_parameters,
           "reset_trip": lambda body: None, "record": parse_record,
           "profile": parse_profile, "heater_off": parse_hold}


def _clean(obj):
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    return obj


def to_json(obj) -> str:
    try:
        return json.dumps(obj, allow_nan=False, separators=(",", ":"))
    except ValueError:
        return json.dumps(_clean(obj), separators=(",", ":"))


def _error(status: int, message: str, **extra) -> web.Response:
    return web.json_response({"ok": False, "error": message, **extra}, status=status,
                             dumps=to_json)


class Viewer:
    """One open WebSocket: the bench it watches and the last row it was sent; or, for the
    fleet page, where each bench's sparkline stands (its last row seq and point time)."""

    def __init__(self, ws: web.WebSocketResponse, bench: str | None,
                 fleet: bool = False) -> None:
        self.ws, self.bench, self.seq, self.state_at = ws, bench, 0, 0.0
        self.fleet, self.summary_at = fleet, 0.0
        self.tiles: dict[str, tuple[int, float | None]] = {}


class FleetRound:
    """What one beat of the fleet frames sends the fleet pages, each piece worked out once
    for all of them: the benches' summaries, each bench's new sparkline points from a cursor,
    and the frames' JSON (viewers in step get the same frame)."""

    def __init__(self, hub: ConsoleHub, summary_due: bool) -> None:
        self.hub, self.summary_due = hub, summary_due
        self.benches = hub.benches()
        self.frames: dict[tuple, str] = {}
        self._summary: dict | None = None
        self._points: dict[tuple, tuple] = {}

    def summary(self) -> dict:
        if self._summary is None:
            self._summary = self.hub.fleet()
        return self._summary

    def tile_points(self, bench: str, seq: int, last_t: float | None) -> tuple:
        key = (bench, seq, last_t)
        if key not in self._points:
            self._points[key] = self.hub.tile_points(bench, seq, last_t)
        return self._points[key]

    def cursor_after(self, bench: str, cursor: tuple[int, float | None]
                     ) -> tuple[int, float | None]:
        """Where a viewer's sparkline of ``bench`` stands once sent this round's frame."""
        _, seq, last_t = self.tile_points(bench, *cursor)
        return seq, last_t


class ConsoleServer:
    def __init__(self, hub: ConsoleHub, access: AccessPolicy, host: str = "127.0.0.1",
                 port: int = 8326, runs_dir: str | Path = "runs",
                 limiter: RateLimiter | None = None) -> None:
        self.hub, self.access, self.host, self.port = hub, access, host, port
        self.runs_dir = Path(runs_dir)
        self.limiter = limiter or RateLimiter()
        self.viewers: set[Viewer] = set()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._wake: asyncio.Event | None = None
        self._woken = False

    # ---- the app ------------------------------------------------------------------------
    def app(self) -> web.Application:
        app = web.Application(middlewares=[self._headers], client_max_size=64 * 1024)
        app.router.add_get("/", self._index)
        app.router.add_get("/bench", self._page("index.html"))
        app.router.add_get("/fleet", self._page("fleet.html"))
        app.router.add_static("/static/", STATIC_DIR, show_index=False, follow_symlinks=False)
        app.router.add_get("/ws", self._websocket)
        app.router.add_get("/api/benches", self._benches)
        app.router.add_get("/api/fleet", self._fleet)
        app.router.add_get("/api/state", self._state)
        app.router.add_get("/api/rows", self._rows)
        app.router.add_get("/api/run.mcap", self._download("mcap"))
        app.router.add_get("/api/run.csv", self._download("csv"))
        for kind in PARSERS:
            app.router.add_post(f"/api/{kind}", self._control_handler(kind))
        app.router.add_get("/runs/{run}/{name}", self._run_file)
        return app

    @web.middleware
    async def _headers(self, request, handler):
        response = await handler(request)
        response.headers.setdefault(
            "Content-Security-Policy",
            f"default-src 'self'; img-src 'self' data:; style-src 'self' 'unsafe-inline'; "
            f"connect-src 'self' ws://{request.host}; frame-ancestors 'none'")
        response.headers.setdefault("X-Content-Type-Options", "nosniff")
        response.headers.setdefault("Cache-Control", "no-cache")
        return response

    async def _index(self, request):
        page = "fleet.html" if len(self.hub.benches()) > 1 else "index.html"
        return await self._page(page)(request)

    def _page(self, name: str):
        async def page(request):
            if not self.access.host_ok(request.host):
                return _error(403, "this console answers only to this machine's name")
            return web.FileResponse(STATIC_DIR / name)
        return page

    async def _fleet(self, request):
        return web.json_response(self.hub.fleet(), dumps=to_json)

    async def _benches(self, request):
        return web.json_response({"benches": self.hub.benches(),
                                  "token_required": self.access.token_required}, dumps=to_json)

    def _bench_arg(self, request) -> str | None:
        benches = self.hub.benches()
        bench = request.query.get("bench") or (benches[0] if benches else None)
        return bench if bench in benches else None

    async def _state(self, request):
        bench = self._bench_arg(request)
        if bench is None:
            return _error(404, f"unknown bench; benches: {self.hub.benches()}")
        return web.json_response(self.hub.view(bench), dumps=to_json)

    async def _rows(self, request):
        bench = self._bench_arg(request)
        if bench is None:
            return _error(404, f"unknown bench; benches: {self.hub.benches()}")
        try:
            after = int(request.query.get("after", "0"))
        except ValueError:
            return _error(400, "after must be an integer (a row's seq)")
        rows, seq = self.hub.rows_after(bench, after)
        return web.json_response({"bench": bench, "rows": rows, "seq": seq}, dumps=to_json)

    async def _run_file(self, request):
        path = run_file(self.runs_dir, request.match_info["run"], request.match_info["name"])
        if path is None:
            return _error(404, "no such run file")
        return web.FileResponse(path)

    def _download(self, kind: str):
        async def download(request):
            if not self.access.host_ok(request.host):
                return _error(403, "this console answers only to this machine's name")
            bench = request.query.get("bench")
            if bench not in self.hub.benches():
                return _error(404, f"unknown bench; benches: {self.hub.benches()}")
            rec = (self.hub.view(bench) or {}).get("recording") or {}
            if rec.get("active"):
                return _error(409, "still recording: stop the recording first")
            if not rec.get("dir") or not (Path(rec["dir"]) / "bag").is_dir():
                return _error(404, f"no recording of {bench} by this console yet")
            bag = Path(rec["dir"]) / "bag"
            stem = f"{bench.strip('/') or 'bench'}-{Path(rec['dir']).name}"
            try:
                if kind == "csv":
                    text = await asyncio.to_thread(bag_csv, bag, bench)
                    body, name = text.encode(), f"{stem}.csv"
                    ctype = "text/csv"
                else:
                    name, body = mcap_download(bag)
                    name = f"{stem}{Path(name).suffix}"
                    ctype = "application/zip" if name.endswith(".zip") else \
                        "application/octet-stream"
            except (OSError, ValueError) as exc:
                return _error(500, f"cannot read the recording: {exc}")
            headers = {"Content-Disposition": f'attachment; filename="{name}"'}
            if isinstance(body, Path):
                return web.FileResponse(body, headers={**headers, "Content-Type": ctype})
            return web.Response(body=body, content_type=ctype, headers=headers)
        return download

    # ---- controls -----------------------------------------------------------------------
    def _refusal(self, request) -> web.Response | None:
        """Why this control request may not go ahead, as a response; None if it may (the
        role's bench check follows, once the body names the benches)."""
        if not self.access.host_ok(request.host):
            return _error(403, "this console answers only to this machine's name")
        if not self.access.origin_ok(request.headers.get("Origin"), request.host):
            return _error(403, "controls are accepted only from the console's own page")
        if self.access.role(request.headers.get("Authorization")) is None:
            return _error(401, "this console is bound beyond this machine: every control "
                               "needs a token (the instructor's, printed at its start, or a "
                               "student's; Authorization: Bearer <token>)")
        if request.content_type != "application/json":
            return _error(415, "send the control as JSON (Content-Type: application/json)")
        wait = self.limiter.check(request.remote or "?")
        if wait > 0:
            return _error(429, f"too many controls; wait {wait:.1f} s",
                          retry_after_s=round(wait, 2))
        return None

    def _control_handler(self, kind: str):
        async def handle(request):
            refused = self._refusal(request)
            if refused is not None:
                return refused
            role = self.access.role(request.headers.get("Authorization"))
            try:
                body = await request.json()
            except ValueError:
                return _error(400, "the body is not valid JSON")
            try:
                benches = selected_benches(body, self.hub.benches())
                value = PARSERS[kind](body)
            except ControlError as exc:
                return _error(400, str(exc))
            why = role.refusal(benches)
            if why:
                return _error(403, why, role=role.kind)
            if kind == "profile":
                problems = group_problems(value, self.hub.limits(benches))
                if problems:
                    return _error(400, "the profile was sent to no bench: "
                                  + "; ".join(f"{b}: {p[0]}" for b, p in problems.items()),
                                  problems=problems)
            if kind == "heater_off":  # the driver's SetBool cannot say who: the console can
                value = {"hold": value, "by": f"the {role!r} at the console"}
            futures = {b: asyncio.wrap_future(self.hub.submit(kind, b, value))
                       for b in benches}
            try:
                answers = await asyncio.wait_for(asyncio.gather(*futures.values()),
                                                 CONTROL_TIMEOUT_S)
            except TimeoutError:
                return _error(504, f"no answer from the ROS side within {CONTROL_TIMEOUT_S} s")
            self.wake()
            results = {b: {"ok": ok, "message": m} for b, (ok, m) in zip(futures, answers)}
            if "bench" in body:
                return web.json_response(results[benches[0]], dumps=to_json)
            failed = [b for b, r in results.items() if not r["ok"]]
            message = (f"done on {len(results)} benches" if not failed else
                       f"failed on {', '.join(failed)}: {results[failed[0]]['message']}")
            return web.json_response({"ok": not failed, "message": message,
                                      "results": results}, dumps=to_json)
        return handle

    # ---- live view ----------------------------------------------------------------------
    async def _websocket(self, request):
        # no permessage-deflate: the frames are small JSON, and deflating each one for each
        # page was CPU of the console's for a few hundred bytes saved
        ws = web.WebSocketResponse(heartbeat=20.0, max_msg_size=4096, compress=False)
        if not self.access.host_ok(request.host):
            return _error(403, "this console answers only to this machine's name")
        await ws.prepare(request)
        viewer = Viewer(ws, self._bench_arg(request), request.query.get("view") == "fleet")
        await ws.send_str(to_json({"type": "hello", "benches": self.hub.benches(),
                                   "bench": viewer.bench,
                                   "token_required": self.access.token_required}))
        self.viewers.add(viewer)
        if not viewer.fleet:
            self.hub.view_opened(viewer, viewer.bench)
        self.wake()
        try:
            async for msg in ws:
                if msg.type == WSMsgType.TEXT:
                    self._on_viewer_message(viewer, msg.data)
        finally:
            self.viewers.discard(viewer)
            self.hub.view_opened(viewer, None)
        return ws

    def _on_viewer_message(self, viewer: Viewer, text: str) -> None:
        try:
            msg = json.loads(text)
        except ValueError:
            return
        if isinstance(msg, dict) and msg.get("type") == "bench" and \
                msg.get("bench") in self.hub.benches():
            viewer.bench, viewer.seq, viewer.state_at = msg["bench"], 0, 0.0
            self.hub.view_opened(viewer, viewer.bench)
            self.wake()

    async def _send_fleet(self, viewer: Viewer, now: float, shared: FleetRound) -> None:
        key = tuple(viewer.tiles.get(b, (0, None)) for b in shared.benches)
        summary = shared.summary_due or viewer.summary_at == 0.0
        text = shared.frames.get((key, summary))
        if text is None:  # the viewers in step share one frame (and its JSON)
            points = {}
            for bench, (seq, last_t) in zip(shared.benches, key):
                new, seq, last_t = shared.tile_points(bench, seq, last_t)
                if new:
                    points[bench] = new
            frame = {"type": "fleet", "points": points}
            if summary:
                frame.update(shared.summary(), token_required=self.access.token_required)
            text = shared.frames[(key, summary)] = (to_json(frame) if points or summary
                                                    else "")
        for bench in shared.benches:
            viewer.tiles[bench] = shared.cursor_after(bench, viewer.tiles.get(bench, (0, None)))
        if summary:
            viewer.summary_at = now
        if text:
            await viewer.ws.send_str(text)

    async def _send(self, viewer: Viewer, now: float) -> None:
        if viewer.bench is None:
            benches = self.hub.benches()
            if not benches:
                return
            viewer.bench = benches[0]
            self.hub.view_opened(viewer, viewer.bench)
        rows, viewer.seq = self.hub.rows_after(viewer.bench, viewer.seq)
        if rows:
            await viewer.ws.send_str(to_json({"type": "rows", "bench": viewer.bench,
                                              "rows": rows}))
        if now - viewer.state_at >= STATE_PERIOD_S:
            viewer.state_at = now
            await viewer.ws.send_str(to_json({"type": "state", "benches": self.hub.benches(),
                                              **(self.hub.view(viewer.bench) or {})}))

    async def _broadcast(self) -> None:
        """The bench views: wake on new samples (or every 0.2 s), send each what it lacks,
        pace the frames to at most one per ROW_FRAME_S."""
        while True:
            try:
                await asyncio.wait_for(self._wake.wait(), 0.2)
            except TimeoutError:
                pass
            self._wake.clear()
            self._woken = False
            now = self._loop.time()
            for viewer in [v for v in self.viewers if not v.fleet]:
                try:
                    await self._send(viewer, now)
                except (ConnectionError, RuntimeError):
                    self.viewers.discard(viewer)
            await asyncio.sleep(ROW_FRAME_S)

    async def _fleet_frames(self) -> None:
        """The fleet pages: a frame every FLEET_PERIOD_S on a steady beat (not on wake-ups:
        a point then waits at most one period), the summaries in every SUMMARY_PERIOD_S;
        every page gets its frame in the same round, so they stay in step and share it."""
        beat = self._loop.time()
        summary_at = 0.0
        while True:
            beat = max(beat + FLEET_PERIOD_S, self._loop.time())  # late: no burst after
            await asyncio.sleep(beat - self._loop.time())
            pages = [v for v in self.viewers if v.fleet]
            if not pages:
                continue
            now = self._loop.time()
            shared = FleetRound(self.hub, now - summary_at >= SUMMARY_PERIOD_S - 1e-3)
            if shared.summary_due:
                summary_at = now
            for viewer in pages:
                try:
                    await self._send_fleet(viewer, now, shared)
                except (ConnectionError, RuntimeError):
                    self.viewers.discard(viewer)

    def wake(self) -> None:
        """Thread-safe: there is something new to send."""
        if self._loop is None or self._woken:
            return
        self._woken = True
        try:
            self._loop.call_soon_threadsafe(self._wake.set)
        except RuntimeError:
            pass  # the loop is closing

    # ---- thread -------------------------------------------------------------------------
    def start(self, timeout: float = 10.0) -> ConsoleServer:
        """Serve in a background thread; returns once listening (raises OSError if the
        address cannot be bound)."""
        ready = threading.Event()
        failure: list[BaseException] = []
        self._thread = threading.Thread(target=self._run, args=(ready, failure),
                                        name="pt326-console-http", daemon=True)
        self._thread.start()
        if not ready.wait(timeout):
            raise TimeoutError("the console's web server did not start")
        if failure:
            raise failure[0]
        self.hub.add_listener(self.wake)
        return self

    def _run(self, ready: threading.Event, failure: list) -> None:
        loop = asyncio.new_event_loop()
        asyncio.set_event_loop(loop)
        self._wake = asyncio.Event()
        runner = web.AppRunner(self.app(), access_log=None, handle_signals=False)
        try:
            loop.run_until_complete(runner.setup())
            site = web.TCPSite(runner, self.host, self.port)
            loop.run_until_complete(site.start())
            self.port = site._server.sockets[0].getsockname()[1]
        except OSError as exc:
            failure.append(exc)
            ready.set()
            loop.run_until_complete(runner.cleanup())
            loop.close()
            return
        self._loop = loop
        tasks = [loop.create_task(self._broadcast()), loop.create_task(self._fleet_frames())]
        ready.set()
        loop.run_forever()
        for task in tasks:
            task.cancel()
        loop.run_until_complete(asyncio.gather(*tasks, return_exceptions=True))
        loop.run_until_complete(runner.cleanup())
        loop.close()

    def stop(self) -> None:
        self.hub.remove_listener(self.wake)
        loop, self._loop = self._loop, None
        if loop is not None:
            loop.call_soon_threadsafe(loop.stop)
        if self._thread is not None:
            self._thread.join(timeout=10.0)
            self._thread = None

    @property
    def url(self) -> str:
        host = self.host if ":" not in self.host else f"[{self.host}]"
        if host in ("0.0.0.0", "[::]"):
            host = "127.0.0.1" if host == "0.0.0.0" else "[::1]"
        return f"http://{host}:{self.port}/"
