"""The pick service's HTTP application (FastAPI): one warm `Picker`, and a live web view.

- `POST /pick`: a multipart form of the pick command's loose files, `color` (PNG), `depth`
  (uint16 PNG in units of the intrinsics' `depth_scale`), `intrinsics` (the capture format's
  intrinsics.json) and optionally `extrinsics` (extrinsics.json), each an uploaded file, and
  optionally `frame_id` (text: the answer's frame id, default "frame"). Answers the
  `binpick.pick/1` JSON of `python -m binpick pick` (binpick/picking/answer.py), with
  `timings_s` (`load` included) and the service's `answer_id`.
- `GET /health`: `{"status": "ok"}`; `GET /version`: the project's and its libraries'
  versions, the configuration and how many frames it picks at once.
- `GET /`: the web view (view.html); `GET /answers`: the last `kept_answers` answers, newest
  first, without their masks; `GET /answers/{answer_id}/overlay.png`: an answer's overlay.

Bad requests answer 4xx with `{"error": "<part>: <problem>"}`: a body over `max_upload_bytes`
413 (refused from its Content-Length or while it arrives, before anything is decoded); a form
that misses a part, gives an unknown one or a text field for a file 400; a file the loaders
refuse 400 with the loader's one-line problem (binpick/data/); any other failure 500. The
uploads are written, under fixed names, into a temporary folder of the request's own and
read from there, so nothing a request sends names a file on the server. With a `token`, every request needs
`Authorization: Bearer <token>` (the web view: `?token=<token>` in its address) or gets 401.
Two frames are picked at once when the proposer allows it (`picks_at_once`: the geometric
proposer), else one at a time; uploads arrive concurrently, so a slow client delays no one's
pick, and frames are read and overlays drawn beside the picks (`PickService`).
"""

import asyncio
import collections
import ctypes
import ctypes.util
import dataclasses
import itertools
import platform
import re
import secrets
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from importlib.metadata import version
from pathlib import Path

import cv2
from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import HTMLResponse, JSONResponse, Response
from starlette.datastructures import UploadFile
from starlette.exceptions import HTTPException as StarletteHTTPException

from binpick.core.config import GeometricConfig
from binpick.core.errors import DatasetError
from binpick.core.frame import Frame
from binpick.data.capture import read_capture_frame
from binpick.picking.answer import LIBRARIES, answer_json, overlay_image
from binpick.picking.picker import PickAnswer, Picker

PART_FILES = {
    "color": "color.png",
    "depth": "depth.png",
    "intrinsics": "intrinsics.json",
    "extrinsics": "extrinsics.json",
}
REQUIRED_PARTS = ("color", "depth", "intrinsics")
FRAME_ID_FIELD = "frame_id"
FRAME_ID = re.compile(r"[A-Za-z0-9._-]{1,100}")  # an answer's frame id: a name, never a path
DEFAULT_FRAME_ID = "frame"
VIEW = Path(__file__).with_name("view.html")
LIBC = ctypes.CDLL(ctypes.util.find_library("c") or None)
MALLOC_TRIM, MALLOPT = getattr(LIBC, "malloc_trim", None), getattr(LIBC, "mallopt", None)  # glibc's only
M_ARENA_MAX = -8  # glibc's mallopt parameter: the most heaps (arenas) its threads may use
MALLOC_ARENAS = 2  # docs/serve.md: glibc's default, 8 per core, kept 40 MB more after two picks at once
SERVICE_LIBRARIES = ("fastapi", "starlette", "uvicorn")  # besides those an answer names (answer.LIBRARIES)
# Frames picked at once by a thread-safe picker: one geometric pick keeps about 1.5 of 2 cores
# busy, and two at once answered 1.12 times as many frames per second (docs/serve.md).
PICKS_AT_ONCE = 2


def picks_at_once(picker: Picker) -> int:
    """How many frames the service picks at once: PICKS_AT_ONCE with the geometric proposer, which
    keeps nothing between calls; one with a SAM backend, whose model holds the image it works on."""
    return PICKS_AT_ONCE if isinstance(picker.config.proposals, GeometricConfig) else 1


class TooLarge(Exception):
    """The request body passed the upload limit while it arrived."""


class BadRequest(ValueError):
    """A pick request whose form is wrong: the message names the part."""


def error_response(status: int, message: str) -> JSONResponse:
    return JSONResponse({"error": message}, status_code=status)


class UploadLimit:
    """ASGI middleware: a request body over `max_bytes` is answered 413, from its Content-Length
    before it is read, else as soon as the bytes received pass the limit."""

    def __init__(self, app: object, max_bytes: int) -> None:
        self.app, self.max_bytes = app, max_bytes

    async def __call__(self, scope: dict, receive, send) -> None:
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        length = dict(scope["headers"]).get(b"content-length", b"0")
        limit = f"the upload limit of {self.max_bytes} bytes (serve --max-upload-mb)"
        if not length.isdigit() or int(length) > self.max_bytes:
            return await error_response(413, f"request: a body of {length.decode()} bytes is over {limit}")(
                scope, receive, send
            )
        received = 0

        async def counted() -> dict:
            nonlocal received
            message = await receive()
            received += len(message.get("body", b""))
            if received > self.max_bytes:
                raise TooLarge
            return message

        try:
            await self.app(scope, counted, send)
        except TooLarge:
            await error_response(413, f"request: the body passed {limit}")(scope, receive, send)


class TokenCheck:
    """ASGI middleware: with a `token`, a request without it (`Authorization: Bearer <token>`, or
    `?token=<token>` for the web view in a browser) is answered 401."""

    def __init__(self, app: object, token: str | None) -> None:
        self.app, self.token = app, token

    async def __call__(self, scope: dict, receive, send) -> None:
        if scope["type"] == "http" and self.token is not None and not self.authorised(Request(scope)):
            while (await receive()).get("more_body"):  # read and dropped (the upload limit holds), so the
                pass  # client, still sending, reads the answer
            response = error_response(401, "request: a valid token is required (Authorization: Bearer <token>)")
            return await response(scope, receive, send)
        return await self.app(scope, receive, send)

    def authorised(self, request: Request) -> bool:
        given = request.headers.get("authorization", "")
        given = given[len("Bearer ") :] if given.startswith("Bearer ") else request.query_params.get("token", "")
        return secrets.compare_digest(given.encode(), self.token.encode())


async def form_parts(request: Request, max_bytes: int) -> tuple[dict[str, bytes], str]:
    """The uploaded files of a pick request by part name, and its frame id; BadRequest saying
    which part is missing, unknown or not a file."""
    if not request.headers.get("content-type", "").startswith("multipart/form-data"):
        raise BadRequest("request: expected a multipart/form-data body with the parts " + ", ".join(PART_FILES))
    form = await request.form(max_files=len(PART_FILES), max_fields=len(PART_FILES) + 1, max_part_size=max_bytes)
    unknown = sorted(set(form.keys()) - set(PART_FILES) - {FRAME_ID_FIELD})
    if unknown:
        raise BadRequest(f"{unknown[0]}: not a part of a pick request (its parts: {', '.join(PART_FILES)}, frame_id)")
    frame_id = form.get(FRAME_ID_FIELD, DEFAULT_FRAME_ID)
    if not isinstance(frame_id, str) or not FRAME_ID.fullmatch(frame_id):
        raise BadRequest(f"{FRAME_ID_FIELD}: must be a name of 1-100 letters, digits, '.', '_' or '-'")
    parts = {}
    for name in PART_FILES:
        value = form.get(name)
        if value is None:
            if name in REQUIRED_PARTS:
                raise BadRequest(f"{name}: missing (a pick request needs {', '.join(REQUIRED_PARTS)})")
            continue
        if not isinstance(value, UploadFile):
            raise BadRequest(
                f"{name}: expected an uploaded file, got a text field (the service reads no file of its own)"
            )
        parts[name] = await value.read()
    return parts, frame_id


def limit_malloc_arenas() -> None:
    """At most MALLOC_ARENAS heaps for the process's threads (glibc's `mallopt`; nothing elsewhere),
    set before they start: each picking thread, OpenCV's and NumPy's would otherwise hold a heap
    of its own, with the freed pages of its largest pick. Called by the command, which owns the process."""
    if MALLOPT is not None:
        MALLOPT(M_ARENA_MAX, MALLOC_ARENAS)


def release_freed_memory() -> None:
    """Give the heap's freed pages back to the system (glibc's `malloc_trim`; nothing elsewhere):
    a pick allocates and frees many large arrays, whose pages glibc otherwise keeps (over 1,000
    requests of benchmarks/serve_load.py the service grew by 67.0 MB without it, 28.7 MB with it)."""
    if MALLOC_TRIM is not None:
        MALLOC_TRIM(0)


class PickService:
    """The state behind the application: the picker, its threads, the last answers.

    A request's frame is read from its uploads on the `frames` thread, picked on a `worker`
    thread (`picks_at_once` of them), and its overlay for the web view drawn on the `frames`
    thread after the answer is sent: with several clients, one frame is read and another's
    overlay drawn while the picker works, and the picker waits for neither."""

    def __init__(self, picker: Picker, kept_answers: int) -> None:
        self.picker = picker
        # A fixed set of threads picks: each thread keeps one malloc arena (a pool that grew and
        # shrank its threads grew the service by 130 MB over 280 requests).
        self.picks_at_once = picks_at_once(picker)
        self.worker = ThreadPoolExecutor(max_workers=self.picks_at_once, thread_name_prefix="picker")
        self.frames = ThreadPoolExecutor(max_workers=1, thread_name_prefix="frames")
        self.answers: collections.deque = collections.deque(maxlen=kept_answers)
        self.ids = itertools.count(1)

    def load(self, parts: dict[str, bytes], frame_id: str) -> tuple[Frame, float]:
        """The frame of the uploaded files (DatasetError naming the part on bad input), and the
        seconds reading it took."""
        start = time.perf_counter()
        with tempfile.TemporaryDirectory(prefix="binpick-serve-") as folder:
            paths = {name: Path(folder) / PART_FILES[name] for name in parts}
            for name, data in parts.items():
                paths[name].write_bytes(data)
            try:
                frame = read_capture_frame(paths["color"], paths["depth"], paths["intrinsics"], paths.get("extrinsics"))
            except DatasetError as error:
                part = next((n for n, p in paths.items() if p == error.path), "request")
                raise DatasetError(part, error.problem) from None
        return dataclasses.replace(frame, frame_id=frame_id), time.perf_counter() - start

    def answer(self, frame: Frame, loaded_s: float) -> dict:
        """The pick JSON of `frame`, kept for the web view with its overlay to come (`draw`)."""
        answer = self.picker(frame)
        result = answer_json(answer)
        result["timings_s"] = {"load": loaded_s, **answer.timings_s, "total": loaded_s + sum(answer.timings_s.values())}
        result["answer_id"] = next(self.ids)
        overlay = self.frames.submit(self.draw, frame, answer)
        self.answers.appendleft({"answer": result, "received": time.time(), "overlay": overlay})
        release_freed_memory()
        return result

    def draw(self, frame: Frame, answer: PickAnswer) -> bytes:
        """The PNG of an answer's overlay (binpick/picking/answer.py)."""
        png = cv2.imencode(".png", cv2.cvtColor(overlay_image(frame, answer), cv2.COLOR_RGB2BGR))[1].tobytes()
        release_freed_memory()
        return png


def answer_summary(kept: dict) -> dict:
    """What the web view shows of an answer: everything but the masks."""
    answer = kept["answer"]
    picks = [{k: v for k, v in p.items() if k != "mask"} for p in answer["picks"]]
    return {**{k: v for k, v in answer.items() if k != "picks"}, "picks": picks, "received": kept["received"]}


def create_app(
    picker: Picker, token: str | None = None, max_upload_bytes: int = 64 * 2**20, kept_answers: int = 20
) -> FastAPI:
    """The service's application (module docstring) around a warm `picker`."""
    service = PickService(picker, kept_answers)
    app = FastAPI(title="binpick pick service", docs_url=None, redoc_url=None, openapi_url=None)

    @app.post("/pick")
    async def pick(request: Request) -> JSONResponse:
        try:
            parts, frame_id = await form_parts(request, max_upload_bytes)
            loop = asyncio.get_running_loop()
            frame, loaded_s = await loop.run_in_executor(service.frames, service.load, parts, frame_id)
            return JSONResponse(await loop.run_in_executor(service.worker, service.answer, frame, loaded_s))
        except (DatasetError, BadRequest) as error:
            return error_response(400, str(error))

    @app.exception_handler(StarletteHTTPException)
    async def http_error(request: Request, error: StarletteHTTPException) -> JSONResponse:
        return error_response(error.status_code, f"request: {error.detail}")  # e.g. a malformed multipart body

    @app.exception_handler(RequestValidationError)
    async def invalid_request(request: Request, error: RequestValidationError) -> JSONResponse:
        where = ", ".join(".".join(map(str, e["loc"])) + f": {e['msg']}" for e in error.errors())
        return error_response(400, f"request: {where}")  # e.g. /answers/x/overlay.png

    @app.exception_handler(Exception)
    async def internal_error(request: Request, error: Exception) -> JSONResponse:
        return error_response(500, f"internal error ({type(error).__name__}: {error}); the service goes on")

    @app.get("/health")
    async def health() -> dict:
        return {"status": "ok"}

    @app.get("/version")
    async def versions() -> dict:
        libraries = {name: version(name) for name in (*LIBRARIES, *SERVICE_LIBRARIES)}
        versions = {"binpick": version("binpick"), "python": platform.python_version(), **libraries}
        return {"versions": versions, "configuration": picker.summary, "picks_at_once": service.picks_at_once}

    @app.get("/answers")
    async def answers() -> list[dict]:
        return [answer_summary(kept) for kept in list(service.answers)]

    @app.get("/answers/{answer_id}/overlay.png")
    async def overlay(answer_id: int) -> Response:
        kept = next((k for k in list(service.answers) if k["answer"]["answer_id"] == answer_id), None)
        if kept is None:
            return error_response(404, f"answer {answer_id}: not among the last {kept_answers} answers")
        return Response(await asyncio.wrap_future(kept["overlay"]), media_type="image/png")

    @app.get("/")
    async def view() -> HTMLResponse:
        return HTMLResponse(VIEW.read_text())

    app.add_middleware(TokenCheck, token=token)
    app.add_middleware(UploadLimit, max_bytes=max_upload_bytes)  # the outermost: before the token is read
    return app
