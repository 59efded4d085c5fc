"""Reading the loaders' text files (camera_params.txt, intrinsics.json, gt json) with errors that name the file."""

import functools
import gzip
import io
import json
import zlib
from collections import Counter
from pathlib import Path

from binpick.core.errors import DatasetError

GZIP_SUFFIX = ".gz"
# Largest text a `.gz` file may expand to (bytes): BOP scene files are a few MB; a file that
# expands past it (a decompression bomb) is refused before it fills the memory.
MAX_GUNZIPPED_BYTES = 256 * 2**20


def read_text(path: Path) -> str:
    """The text of a UTF-8 file (gzip-compressed when its name ends in `.gz`); a leading UTF-8 BOM is dropped.

    Raises DatasetError naming the file when it is missing, a folder, unreadable, not gzip
    (a `.gz` name) or not UTF-8.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise DatasetError(path, "file not found") from None
    except IsADirectoryError:
        raise DatasetError(path, "is a folder, expected a file") from None
    except PermissionError:
        raise DatasetError(path, "no permission to read the file") from None
    if path.name.endswith(GZIP_SUFFIX):
        try:
            data = gzip.GzipFile(fileobj=io.BytesIO(data)).read(MAX_GUNZIPPED_BYTES + 1)
        except (OSError, EOFError, zlib.error) as exc:
            raise DatasetError(path, f"not a readable gzip file ({exc})") from None
        if len(data) > MAX_GUNZIPPED_BYTES:
            raise DatasetError(
                path, f"expands to more than {MAX_GUNZIPPED_BYTES // 2**20} MB (MAX_GUNZIPPED_BYTES): not read"
            )
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise DatasetError(path, f"not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start})") from None


def _dict_of_unique_keys(path: Path, pairs: list[tuple[str, object]]) -> dict[str, object]:
    """A JSON object's (key, value) pairs as a dict; DatasetError when a key is given twice (json
    would keep the last)."""
    repeated = sorted(key for key, n in Counter(key for key, _ in pairs).items() if n > 1)
    if repeated:
        raise DatasetError(path, f"key(s) given more than once in a JSON object: {', '.join(repeated)}")
    return dict(pairs)


def read_json(path: Path) -> object:
    """The parsed content of a UTF-8 JSON file (`NaN` and `Infinity` parse as floats: check the values).

    Raises DatasetError naming the file as `read_text` does, and when the text is not
    JSON or an object gives a key twice.
    """
    path = Path(path)
    text = read_text(path)
    try:
        return json.loads(text, object_pairs_hook=functools.partial(_dict_of_unique_keys, path))
    except json.JSONDecodeError as exc:
        raise DatasetError(path, f"not valid JSON ({exc})") from None
