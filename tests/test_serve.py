"""The pick service as a cell and an operator use it: started as a real process on a loopback
port, called over HTTP (a pick, every kind of bad request, the token, concurrent and slow
clients), and its web view opened in a real headless browser."""

import json
import os
import shutil
import socket
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from binpick.data.capture import read_capture_frame
from binpick.picking.answer import answer_json
from binpick.picking.picker import Picker, pick_config
from binpick.service.client import PickServiceError, multipart_body, post, request_pick
from binpick.service.files import frame_files
from tests.conftest import PROJECT
from tests.test_pick import synthetic_scene_frame

pytest.importorskip("fastapi", reason="the pick service needs the serve extra (pip install -e '.[serve]')")
pytestmark = pytest.mark.stage  # every test starts the service as a process
TOKEN = "0123456789abcdef0123"
UPLOAD_LIMIT_MB = 4


@pytest.fixture(scope="module")
def frames() -> dict[str, dict[str, bytes]]:
    return {name: frame_files(synthetic_scene_frame(scene)) for name, scene in (("a", 8), ("b", 3))}


def expected_picks(files: dict[str, bytes], tmp_path: Path) -> list[tuple]:
    """(rank, mask id, score) of each pick of the pick command's in-process answer for the files."""
    for name, data in files.items():
        (tmp_path / name).write_bytes(data)
    frame = read_capture_frame(tmp_path / "color", tmp_path / "depth", tmp_path / "intrinsics")
    answer = answer_json(Picker(pick_config("final", "geometric"), "final")(frame))
    return picks_of(answer)


def picks_of(answer: dict) -> list[tuple]:
    return [(p["rank"], p["mask_id"], round(p["score"], 9)) for p in answer["picks"]]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextmanager
def running_service(*args: str, token: str | None = None) -> Iterator[tuple[str, subprocess.Popen]]:
    """`python -m binpick serve` on a free loopback port, until it answers /health."""
    port = free_port()
    env = {k: v for k, v in os.environ.items() if k != "BINPICK_SERVE_TOKEN"}
    env |= {"BINPICK_SERVE_TOKEN": token} if token else {}
    command = [sys.executable, "-m", "binpick", "serve", "--port", str(port), *args]
    process = subprocess.Popen(command, cwd=PROJECT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 120
        while True:
            assert process.poll() is None, process.stderr.read()
            try:
                headers = {"Authorization": f"Bearer {token}"} if token else {}
                request = urllib.request.Request(url + "/health", headers=headers)
                with urllib.request.urlopen(request, timeout=2) as response:
                    assert json.loads(response.read()) == {"status": "ok"}
                    break
            except OSError:
                assert time.monotonic() < deadline, "the service did not answer /health in 120 s"
                time.sleep(0.3)
        yield url, process
    finally:
        process.terminate()
        process.wait(timeout=30)


@pytest.fixture(scope="module")
def service() -> Iterator[tuple[str, subprocess.Popen]]:
    with running_service("--max-upload-mb", str(UPLOAD_LIMIT_MB), "--kept-answers", "5") as running:
        yield running


def get(url: str, token: str | None = None) -> tuple[int, bytes]:
    request = urllib.request.Request(url, headers={"Authorization": f"Bearer {token}"} if token else {})
    try:
        with urllib.request.urlopen(request, timeout=30) as response:
            return response.status, response.read()
    except urllib.error.HTTPError as error:
        return error.code, error.read()


def test_a_pick_over_http_is_the_pick_commands_answer(service, frames, tmp_path: Path) -> None:
    url, _ = service
    files = frames["a"]
    answer = request_pick(url, files["color"], files["depth"], files["intrinsics"])
    assert answer["schema"] == "binpick.pick/1" and answer["status"] == "pick" and answer["frame"]["id"] == "frame"
    assert picks_of(answer) == expected_picks(frames["a"], tmp_path)
    assert set(answer["timings_s"]) == {"load", "proposals", "features", "score", "pose", "total"}
    status, version = get(url + "/version")
    assert status == 200 and json.loads(version)["configuration"]["weights_name"] == "final"
    assert json.loads(version)["picks_at_once"] == 2  # the geometric proposer: two frames at once


def send(url: str, files: dict[str, bytes], fields: dict[str, str] | None = None) -> dict:
    body, content_type = multipart_body(files, fields or {})
    return post(url + "/pick", body, content_type)


def with_part(files: dict[str, bytes], name: str, data: bytes | None) -> dict[str, bytes]:
    changed = dict(files)
    if data is None:
        changed.pop(name)
    else:
        changed[name] = data
    return changed


def bad_requests(files: dict[str, bytes]) -> dict[str, tuple[Callable, int, str]]:
    intrinsics = json.loads(files["intrinsics"])
    small_depth = cv2.imencode(".png", np.zeros((240, 320), np.uint16))[1].tobytes()
    return {  # case: (send it, status, part of the message)
        "missing part": (lambda u: send(u, with_part(files, "depth", None)), 400, "depth: missing"),
        "a path in a field": (
            lambda u: send(u, with_part(files, "color", None), {"color": "/etc/passwd"}),
            400,
            "color: expected an uploaded file, got a text field",
        ),
        "unknown part": (lambda u: send(u, files | {"script": b"x"}), 400, "script: not a part of a pick request"),
        "wrong type": (
            lambda u: send(u, with_part(files, "color", files["intrinsics"])),
            400,
            "color: not a readable PNG image",
        ),
        "truncated PNG": (
            lambda u: send(u, with_part(files, "depth", files["depth"][:200])),
            400,
            "depth: not a readable PNG image",
        ),
        "8-bit depth": (
            lambda u: send(
                u, with_part(files, "depth", cv2.imencode(".png", np.zeros((480, 640), np.uint8))[1].tobytes())
            ),
            400,
            "depth: ",
        ),
        "mismatched sizes": (lambda u: send(u, with_part(files, "depth", small_depth)), 400, "depth: depth is 320x240"),
        "NaN intrinsics": (
            lambda u: send(u, with_part(files, "intrinsics", json.dumps(intrinsics | {"fx": float("nan")}).encode())),
            400,
            "intrinsics: fx must be a finite number > 0, got nan",
        ),
        "intrinsics not JSON": (
            lambda u: send(u, with_part(files, "intrinsics", b"{")),
            400,
            "intrinsics: not valid JSON",
        ),
        "a frame id that is a path": (
            lambda u: send(u, files, {"frame_id": "../etc"}),
            400,
            "frame_id: must be a name",
        ),
        "malformed multipart": (
            lambda u: post(u + "/pick", b"--b\r\nno header here\r\n\r\n", "multipart/form-data; boundary=b"),
            400,
            "request: ",
        ),
        "not multipart": (
            lambda u: post(u + "/pick", b'{"color": "x"}', "application/json"),
            400,
            "expected a multipart/form-data body",
        ),
    }


def test_every_bad_request_gets_a_4xx_json_error_and_the_service_keeps_answering(service, frames, tmp_path) -> None:
    url, process = service
    cases = bad_requests(frames["a"])
    for case, (attempt, status, message) in cases.items():
        with pytest.raises(PickServiceError) as error:
            attempt(url)
        assert (error.value.status, message in error.value.message) == (status, True), (case, error.value)
    for address, status in (("/answers/x/overlay.png", 400), ("/answers/99999/overlay.png", 404)):
        answered, body = get(url + address)
        assert answered == status and "error" in json.loads(body), address
    assert process.poll() is None
    assert picks_of(send(url, frames["b"], {"frame_id": "after-the-bad-ones"})) == expected_picks(frames["b"], tmp_path)


def test_requests_at_once_get_their_own_answers(service, frames, tmp_path) -> None:
    url, _ = service
    expected = {}
    for name, files in frames.items():
        (tmp_path / name).mkdir()
        expected[name] = expected_picks(files, tmp_path / name)
    answers: dict[str, dict] = {}

    def client(index: int) -> None:
        name = "ab"[index % 2]
        answers[f"{name}{index}"] = send(url, frames[name], {"frame_id": f"{name}{index}"})

    threads = [threading.Thread(target=client, args=(i,)) for i in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=120)
    assert sorted(answers) == ["a0", "a2", "b1", "b3"]
    for frame_id, answer in answers.items():
        assert answer["frame"]["id"] == frame_id and picks_of(answer) == expected[frame_id[0]]


def test_a_sam_backend_picks_one_frame_at_a_time() -> None:
    """Its model holds the image it works on: two threads on one would mix their frames up."""
    from binpick.service.app import PICKS_AT_ONCE, picks_at_once

    for backend in ("sam", "sam_prompted", "sam2"):
        assert picks_at_once(SimpleNamespace(config=pick_config("final", backend))) == 1, backend
    assert picks_at_once(SimpleNamespace(config=pick_config("final", "geometric"))) == PICKS_AT_ONCE


def raw_request(url: str, head: bytes, body: bytes = b"") -> tuple[int, dict]:
    """Status and JSON of the answer to a request written byte by byte (`head` up to its blank line)."""
    port = int(url.rsplit(":", 1)[1])
    with socket.create_connection(("127.0.0.1", port), timeout=30) as connection:

        def write() -> None:  # beside the reading: a refused body is not read to its end
            try:
                connection.sendall(head + body)
            except OSError:
                pass

        writer = threading.Thread(target=write, daemon=True)
        writer.start()
        answer = b""
        while b"\r\n\r\n" not in answer or len(answer.split(b"\r\n\r\n", 1)[1]) < content_length(answer):
            chunk = connection.recv(65536)
            if not chunk:
                break
            answer += chunk
    status_line, _, rest = answer.partition(b"\r\n")
    return int(status_line.split()[1]), json.loads(rest.split(b"\r\n\r\n", 1)[1])


def content_length(answer: bytes) -> int:
    for line in answer.split(b"\r\n\r\n", 1)[0].split(b"\r\n")[1:]:
        name, _, value = line.partition(b":")
        if name.strip().lower() == b"content-length":
            return int(value)
    return 0


def test_an_oversized_upload_is_refused_before_it_is_read(service) -> None:
    """From its Content-Length, before the body is sent; and a chunked body once it passes the limit."""
    url, process = service
    limit = UPLOAD_LIMIT_MB * 2**20
    head = b"POST /pick HTTP/1.1\r\nHost: x\r\nContent-Type: multipart/form-data; boundary=b\r\n"
    status, error = raw_request(url, head + f"Content-Length: {limit + 1}\r\n\r\n".encode())
    assert status == 413 and "over the upload limit" in error["error"]
    chunk = b"x" * 2**20
    chunked = b"".join(f"{len(chunk):x}\r\n".encode() + chunk + b"\r\n" for _ in range(UPLOAD_LIMIT_MB + 1))
    status, error = raw_request(url, head + b"Transfer-Encoding: chunked\r\n\r\n", chunked + b"0\r\n\r\n")
    assert status == 413 and "passed the upload limit" in error["error"]
    assert process.poll() is None


def test_a_slow_client_does_not_block_the_others(service, frames) -> None:
    url, _ = service
    port = int(url.rsplit(":", 1)[1])
    with socket.create_connection(("127.0.0.1", port)) as slow:  # announces a body it never finishes
        slow.sendall(b"POST /pick HTTP/1.1\r\nHost: x\r\nContent-Type: multipart/form-data; boundary=b\r\n")
        slow.sendall(b"Content-Length: 100000\r\n\r\n--b\r\n")
        start = time.monotonic()
        answer = send(url, frames["a"], {"frame_id": "beside-a-slow-client"})
        assert answer["status"] == "pick" and time.monotonic() - start < 30


def test_a_token_is_required_once_set_and_an_open_address_needs_one(frames) -> None:
    with running_service(token=TOKEN) as (url, _):
        body, content_type = multipart_body(frames["a"], {})
        for token in (None, "wrong-token-of-some-length"):
            with pytest.raises(PickServiceError) as error:
                post(url + "/pick", body, content_type, token)
            assert error.value.status == 401 and "token" in error.value.message
        assert post(url + "/pick", body, content_type, TOKEN)["status"] == "pick"
        assert get(url + "/answers")[0] == 401 and get(url + "/answers", TOKEN)[0] == 200
    refused = subprocess.run(
        [sys.executable, "-m", "binpick", "serve", "--host", "0.0.0.0", "--port", str(free_port())],
        cwd=PROJECT,
        env={k: v for k, v in os.environ.items() if k != "BINPICK_SERVE_TOKEN"},
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert refused.returncode == 2 and "set a token in BINPICK_SERVE_TOKEN" in refused.stderr


def chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.mark.skipif(chromium() is None, reason="no chromium (apt-get install chromium; .ci/run installs it)")
def test_the_web_view_shows_a_pick_in_a_real_browser(service, frames, tmp_path) -> None:
    url, _ = service
    answer = send(url, frames["a"], {"frame_id": "seen-in-the-browser"})
    browser = [chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--virtual-time-budget=8000"]
    dom = subprocess.run([*browser, "--dump-dom", url + "/"], capture_output=True, text=True, timeout=120)
    assert dom.returncode == 0, dom.stderr[-2000:]
    card = f'id="answer-{answer["answer_id"]}"'
    assert card in dom.stdout and "seen-in-the-browser" in dom.stdout
    overlay = f"/answers/{answer['answer_id']}/overlay.png"
    assert f'src="{overlay}"' in dom.stdout
    status, png = get(url + overlay)
    assert status == 200 and cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR).shape == (480, 640, 3)
    shot = tmp_path / "view.png"
    result = subprocess.run(
        [*browser, "--window-size=1400,900", f"--screenshot={shot}", url + "/"], capture_output=True, timeout=120
    )
    assert result.returncode == 0 and cv2.imread(str(shot)).shape == (900, 1400, 3)
