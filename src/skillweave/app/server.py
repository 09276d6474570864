"""FastAPI app: static page, ``/health``, the teleop websocket and the JSON endpoints of the other pages.

Everything a client sends passes :func:`protocol.parse` (size limit, JSON, schema); library errors
(:class:`InvalidInputError`: unknown user type, node out of range...) become ``{"error": ...}`` answers the
page shows, and the server keeps running. The teleop websocket ticks at the control rate per tab.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import socket
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import uvicorn
from fastapi import FastAPI, Request, WebSocket, WebSocketDisconnect
from fastapi.responses import FileResponse, JSONResponse
from fastapi.staticfiles import StaticFiles
from starlette.concurrency import run_in_threadpool

from skillweave.core.validation import InvalidInputError

from .composition import find_traces, load_trace_text, trace_view
from .gear_teleop import GearTeleopSession
from .inspection_teleop import INSPECTION_TASKS, InspectionTeleopSession
from .labelling import LabelConfig, LabelSession
from .protocol import (
    MAX_HTTP_BODY,
    MAX_TRACE_BODY,
    MAX_WS_MESSAGE,
    TELEOP_ADAPTER,
    FinishMsg,
    GripperMsg,
    KeysMsg,
    LabelAnswer,
    LabelDraw,
    LabelSettings,
    LfiiMsg,
    PingMsg,
    ProtocolError,
    QAAnswer,
    ResetMsg,
    StartMsg,
    parse,
)
from .qa import QASession
from .teleop import TASKS, TeleopConfig, TeleopSession, TeleopStore, check_task

log = logging.getLogger(__name__)
STATIC = resources.files("skillweave.app") / "static"
WS_HARD_LIMIT = 64 * 1024  # uvicorn closes the connection (1009) above this; below it the handler answers


@dataclass
class AppConfig:
    """Args:
    data_dir: where recordings (``navigation2d/``), Q&A answers and labels (``labels/``) are kept.
    traces_dir: searched for ``*trace*.json`` files the composition page can open.
    task: the teleop task the page selects first.
    """

    data_dir: Path = Path("outputs/app")
    traces_dir: Path = Path("outputs")
    task: str = "navigation2d"
    teleop: TeleopConfig = field(default_factory=TeleopConfig)
    label: LabelConfig = field(default_factory=LabelConfig)
    qa_samples: int = 20


def _error(status: int, message: str) -> JSONResponse:
    return JSONResponse({"error": message}, status_code=status)


async def _read(request: Request, limit: int) -> bytes:
    """At most ``limit`` bytes of the body (a missing or lying Content-Length cannot make us buffer more)."""
    declared = request.headers.get("content-length")
    if declared is not None and declared.isdigit() and int(declared) > limit:
        raise ProtocolError(f"body of {declared} bytes exceeds the {limit}-byte limit", 413)
    chunks, size = [], 0
    async for chunk in request.stream():
        size += len(chunk)
        if size > limit:
            raise ProtocolError(f"body exceeds the {limit}-byte limit", 413)
        chunks.append(chunk)
    return b"".join(chunks)


async def _body(request: Request, schema: Any, limit: int = MAX_HTTP_BODY) -> Any:
    return parse(await _read(request, limit), schema, limit)


def same_origin(headers: Any) -> bool:
    """A browser names the page's origin; only this server's own page may drive it.

    Websockets are not covered by CORS and a cross-site form can POST, so without this check any web page
    the person visits could steer the robot or write labels through their browser. Clients that send no
    Origin (scripts, tests) are not browsers acting for another site and are let through.
    """
    origin = headers.get("origin")
    return origin is None or urlsplit(origin).netloc == headers.get("host")


def create_app(config: AppConfig | None = None) -> FastAPI:
    cfg = config or AppConfig()
    check_task(cfg.task)
    data_dir = Path(cfg.data_dir)
    store = TeleopStore(data_dir / "navigation2d", cfg.teleop)
    qa = QASession(data_dir / "navigation2d", cfg.teleop.lfii.nodes, n_samples=cfg.qa_samples)
    (data_dir / "labels").mkdir(parents=True, exist_ok=True)
    labels = LabelSession(data_dir / "labels", cfg.label)
    app = FastAPI(title="skillweave", docs_url=None, redoc_url=None, openapi_url=None)
    app.state.store, app.state.qa, app.state.labels = store, qa, labels

    @app.exception_handler(ProtocolError)
    async def _protocol(_: Request, e: ProtocolError) -> JSONResponse:
        return _error(e.status, str(e))

    @app.exception_handler(InvalidInputError)
    async def _invalid(_: Request, e: InvalidInputError) -> JSONResponse:
        return _error(400, str(e))

    @app.middleware("http")
    async def _origin_guard(request: Request, call_next: Any) -> Any:
        if request.method not in ("GET", "HEAD") and not same_origin(request.headers):
            return _error(403, "requests from another site's page are refused")
        return await call_next(request)

    @app.get("/health")
    async def health() -> dict[str, str]:
        return {"status": "ok"}

    @app.get("/")
    async def index() -> FileResponse:
        return FileResponse(str(STATIC / "index.html"), media_type="text/html")

    app.mount("/static", StaticFiles(directory=str(STATIC)), name="static")

    @app.get("/api/config")
    async def api_config() -> dict[str, Any]:
        return {"task": cfg.task, "tasks": list(TASKS), "control_hz": cfg.teleop.control_hz,
                "limits": {"ws_message": MAX_WS_MESSAGE, "http_body": MAX_HTTP_BODY, "trace": MAX_TRACE_BODY}}

    # --- visual Q&A -----------------------------------------------------------------------------
    @app.get("/api/qa")
    async def qa_state() -> dict[str, Any]:
        return qa.state()

    @app.post("/api/qa/build")
    async def qa_build() -> dict[str, Any]:
        await run_in_threadpool(qa.build)
        return qa.state()

    @app.post("/api/qa/answer")
    async def qa_answer(request: Request) -> dict[str, Any]:
        a: QAAnswer = await _body(request, QAAnswer)
        qa.answer(a.node, a.salient)
        return qa.state()

    # --- labelling --------------------------------------------------------------------------------
    @app.get("/api/label")
    async def label_state() -> dict[str, Any]:
        labels.start()  # the model fits on first use, so the other pages never wait for it
        return await run_in_threadpool(labels.state)

    @app.post("/api/label/settings")
    async def label_settings(request: Request) -> dict[str, Any]:
        s: LabelSettings = await _body(request, LabelSettings)
        labels.configure(s.user_type, s.scene)
        return await run_in_threadpool(labels.state)

    @app.post("/api/label/draw")
    async def label_draw(request: Request) -> dict[str, Any]:
        d: LabelDraw = await _body(request, LabelDraw)
        labels.draw(d.z)
        return await run_in_threadpool(labels.state)

    @app.post("/api/label/answer")
    async def label_answer(request: Request) -> dict[str, Any]:
        a: LabelAnswer = await _body(request, LabelAnswer)
        await run_in_threadpool(labels.label, a.query_id, a.valid)
        return await run_in_threadpool(labels.state)

    # --- composition traces ---------------------------------------------------------------------
    @app.get("/api/traces")
    async def traces() -> dict[str, Any]:
        return {"traces": sorted(find_traces(Path(cfg.traces_dir)))}

    @app.get("/api/trace")
    async def trace_get(name: str) -> Any:
        known = find_traces(Path(cfg.traces_dir))
        if name not in known:  # only listed files: no path from the client reaches the filesystem
            return _error(404, f"unknown trace {name!r}; available: {', '.join(sorted(known)) or 'none'}")
        return trace_view(load_trace_text(known[name].read_bytes()), name)

    @app.post("/api/trace")
    async def trace_post(request: Request) -> dict[str, Any]:
        raw = await _read(request, MAX_TRACE_BODY)
        name = request.query_params.get("name", "uploaded trace")[:200]
        return trace_view(load_trace_text(raw), name)

    # --- teleoperation ------------------------------------------------------------------------------
    Session = TeleopSession | GearTeleopSession | InspectionTeleopSession

    def make_session(task: str, seed: int) -> Session:
        if task == "gear_assembly":
            return GearTeleopSession(data_dir / "gear_assembly", seed=seed)
        if task in INSPECTION_TASKS:
            return InspectionTeleopSession(data_dir / task, task, seed=seed, app_hz=cfg.teleop.control_hz)
        return TeleopSession(store, seed=seed)

    @app.websocket("/ws/teleop")
    async def teleop_ws(ws: WebSocket) -> None:
        if not same_origin(ws.headers):
            await ws.close(code=1008, reason="cross-site websocket refused")
            return
        await ws.accept()
        loop = asyncio.get_running_loop()
        # One thread owns the session: a MuJoCo renderer's GL context is bound to the thread that made it,
        # and serialising every call there means ticks and messages never interleave inside a session.
        worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix="teleop")
        session: Session | None = None
        ticker: asyncio.Task[None] | None = None

        async def call(fn: Any, *args: Any) -> Any:
            return await loop.run_in_executor(worker, fn, *args)

        async def send(msg: dict[str, Any]) -> None:
            await ws.send_text(json.dumps(msg))

        def tick() -> tuple[dict[str, Any], str | None]:
            assert session is not None
            err = None
            try:
                session.step()
            except InvalidInputError as e:  # a bad state must not stop the stream: report, keep ticking
                err = str(e)
            return session.frame(), err

        async def tick_loop() -> None:
            period = 1.0 / cfg.teleop.control_hz
            nxt = loop.time()
            while True:
                try:
                    frame, err = await call(tick)
                    if err:
                        await send({"type": "error", "message": err})
                    await send(frame)
                except (WebSocketDisconnect, RuntimeError):
                    return  # the tab went away; the receive loop ends the session
                except Exception as e:  # a bug, not bad input: say so in the page and in the log, stop the stream
                    log.exception("teleop tick failed")
                    with contextlib.suppress(Exception):
                        await send({"type": "error", "message": f"the simulation stopped: {type(e).__name__}: {e}"})
                    return
                nxt += period
                delay = nxt - loop.time()
                if delay < 0:  # fell behind (a refit, a slow client): skip ticks rather than burst
                    nxt, delay = loop.time(), 0.0
                await asyncio.sleep(delay)

        async def stop_ticker() -> None:
            nonlocal ticker
            if ticker is not None:
                ticker.cancel()
                with contextlib.suppress(asyncio.CancelledError, Exception):
                    await ticker
                ticker = None

        try:
            while True:
                m = await ws.receive()
                if m["type"] == "websocket.disconnect":
                    break
                raw = m.get("text") if m.get("text") is not None else m.get("bytes", b"")
                try:
                    msg = parse(raw, TELEOP_ADAPTER, MAX_WS_MESSAGE)
                    if isinstance(msg, StartMsg):
                        check_task(msg.task)
                        if session is None or session.name != msg.task:
                            await stop_ticker()
                            if session is not None:
                                await call(session.close)
                                session = None
                            await send({"type": "loading", "task": msg.task})
                            session = await call(make_session, msg.task, msg.seed or 0)
                        await call(session.set_lfii, msg.lfii)
                        await call(session.reset, msg.seed)
                        if ticker is None:
                            ticker = asyncio.create_task(tick_loop())
                        await send({"type": "started", "task": msg.task})
                    elif isinstance(msg, PingMsg):
                        await send({"type": "pong", "t": msg.t, "server_time": time.time()})
                    elif session is None:
                        raise InvalidInputError("send a 'start' message first")
                    elif isinstance(msg, KeysMsg):
                        await call(session.set_keys, msg.held, msg.seq)
                    elif isinstance(msg, GripperMsg):
                        await call(session.set_gripper, msg.closed, msg.seq)
                    elif isinstance(msg, LfiiMsg):
                        await call(session.set_lfii, msg.on)
                        await call(session.reset)
                    elif isinstance(msg, ResetMsg):
                        await call(session.reset, msg.seed)
                    elif isinstance(msg, FinishMsg):
                        info = await call(session.finish)
                        await send({"type": "episode", "task": session.name, **info, "n_demos": session.n_demos})
                except (ProtocolError, InvalidInputError) as e:
                    await send({"type": "error", "message": str(e)})
        except WebSocketDisconnect:
            pass
        finally:
            await stop_ticker()
            if session is not None:
                with contextlib.suppress(Exception):
                    await call(session.close)
            worker.shutdown(wait=False)

    return app


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def uvicorn_config(app: FastAPI, host: str, port: int) -> uvicorn.Config:
    return uvicorn.Config(app, host=host, port=port, ws_max_size=WS_HARD_LIMIT, log_level="warning",
                          ws_ping_interval=None)


class ServerThread:
    """uvicorn in a background thread (tests, benchmarks): ``with ServerThread(app) as url: ...``."""

    def __init__(self, app: FastAPI, host: str = "127.0.0.1", port: int | None = None):
        self.port = port or free_port()
        self.server = uvicorn.Server(uvicorn_config(app, host, self.port))
        self.thread = threading.Thread(target=self.server.run, name="skillweave-serve", daemon=True)
        self.url = f"http://{host}:{self.port}"

    def __enter__(self) -> str:
        self.thread.start()
        t0 = time.monotonic()
        while not self.server.started:
            if not self.thread.is_alive() or time.monotonic() - t0 > 20:
                raise RuntimeError(f"the server did not start on {self.url}")
            time.sleep(0.02)
        return self.url

    def __exit__(self, *_: Any) -> None:
        self.server.should_exit = True
        self.thread.join(10)


def serve(config: AppConfig, host: str = "127.0.0.1", port: int = 8765) -> None:
    """Blocking: run the app until interrupted (the labelling model starts fitting right away)."""
    app = create_app(config)
    app.state.labels.start()
    uvicorn.Server(uvicorn_config(app, host, port)).run()
