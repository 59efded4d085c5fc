"""A client of the pick service (binpick/service/app.py) on the standard library: what a cell's
Python, the tests and the load benchmark call.

    answer = request_pick("http://127.0.0.1:8000", color_png, depth_png, intrinsics_json)
"""

import json
import secrets
import urllib.error
import urllib.request


class PickServiceError(Exception):
    """The service answered an error: its HTTP status and its `error` message."""

    def __init__(self, status: int, message: str) -> None:
        self.status, self.message = status, message
        super().__init__(f"{status}: {message}")


def multipart_body(files: dict[str, bytes], fields: dict[str, str]) -> tuple[bytes, str]:
    """A multipart/form-data body of `files` (part name -> bytes, sent as files) and text
    `fields`, and its Content-Type."""
    boundary = secrets.token_hex(16)
    chunks = []
    for name, data in files.items():
        head = f'--{boundary}\r\nContent-Disposition: form-data; name="{name}"; filename="{name}"\r\n'
        chunks += [head.encode(), b"Content-Type: application/octet-stream\r\n\r\n", data, b"\r\n"]
    for name, value in fields.items():
        chunks.append(f'--{boundary}\r\nContent-Disposition: form-data; name="{name}"\r\n\r\n{value}\r\n'.encode())
    chunks.append(f"--{boundary}--\r\n".encode())
    return b"".join(chunks), f"multipart/form-data; boundary={boundary}"


def post(url: str, body: bytes, content_type: str, token: str | None = None, timeout_s: float = 60.0) -> dict:
    """POST `body` to `url`; the JSON answer, or PickServiceError with the service's message."""
    headers = {"Content-Type": content_type} | ({"Authorization": f"Bearer {token}"} if token else {})
    request = urllib.request.Request(url, data=body, headers=headers, method="POST")
    try:
        with urllib.request.urlopen(request, timeout=timeout_s) as response:
            return json.loads(response.read())
    except urllib.error.HTTPError as error:
        text = error.read().decode(errors="replace")
        try:
            message = json.loads(text)["error"]
        except (ValueError, KeyError, TypeError):
            message = text
        raise PickServiceError(error.code, message) from None


def request_pick(
    base_url: str,
    color_png: bytes,
    depth_png: bytes,
    intrinsics_json: bytes,
    extrinsics_json: bytes | None = None,
    frame_id: str | None = None,
    token: str | None = None,
    timeout_s: float = 60.0,
) -> dict:
    """The service's `binpick.pick/1` answer for one frame's files (the pick command's loose files)."""
    files = {"color": color_png, "depth": depth_png, "intrinsics": intrinsics_json}
    if extrinsics_json is not None:
        files["extrinsics"] = extrinsics_json
    body, content_type = multipart_body(files, {} if frame_id is None else {"frame_id": frame_id})
    return post(base_url.rstrip("/") + "/pick", body, content_type, token, timeout_s)
