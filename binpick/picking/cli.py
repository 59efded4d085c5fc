"""`python -m binpick pick`: the pick of one camera frame, as JSON (and an overlay image).

    python -m binpick pick --color C.png --depth D.png --intrinsics I.json [--extrinsics E.json]
    python -m binpick pick --dataset DIR --frame ID
        [--weights final] [--proposals geometric] [--top-k 5] [--out pick.json] [--overlay pick.png]
        [Hydra overrides, e.g. pick.disc_radius_mm=8 filter=none]

Loose files are read as one frame of a capture folder (`binpick.data.capture`: colour PNG,
uint16 depth PNG in units of the intrinsics' `depth_scale`), with the `extrinsics.json`
beside `--intrinsics` as the camera pose when `--extrinsics` is not given (a capture
folder's rule; stderr says it was read); `--dataset` opens a Siléane or capture folder or a
BOP split (its format detected). The JSON (`binpick.picking.answer`) goes to `--out`, else
to stdout. Bad input ends with one line naming the file and the problem (exit
status 2), a wrong combination of arguments with argparse's usage error (exit status 2 too);
"nothing to pick" is an answer (exit status 0, `status` says so).

Nothing the command reads is overwritten: an output path that is one of its input files (or
lies in `--dataset`'s folder), the other output, a folder or another non-regular file (a
device), or an overlay not named `.png`, is refused before any work, as a usage error. Each
output is written atomically (`binpick.core.files.write_atomically`: a half-written file never
appears under its name); an output that cannot be written ends with one line naming it (exit
status 2).
"""

import argparse
import json
import sys
import time
from pathlib import Path

import cv2

from binpick.core.compose import bad_input_in_one_line
from binpick.core.errors import DatasetError
from binpick.core.files import write_atomically
from binpick.core.frame import Frame
from binpick.data.capture import extrinsics_beside, read_capture_frame
from binpick.data.datasets import open_dataset_folder
from binpick.picking.answer import answer_json, overlay_image
from binpick.picking.picker import Picker, pick_config


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m binpick pick",
        description="Which object to pick, and where, in one "
        "RGB-D frame: the top candidates with their pick poses, as JSON.",
    )
    p.add_argument("--color", type=Path, help="colour PNG (with --depth and --intrinsics)")
    p.add_argument("--depth", type=Path, help="uint16 depth PNG in units of the intrinsics' depth_scale")
    p.add_argument("--intrinsics", type=Path, help="intrinsics.json of the capture format")
    p.add_argument("--extrinsics", type=Path, help="optional extrinsics.json: the camera-to-world pose")
    p.add_argument("--dataset", type=Path, help="a Siléane or capture folder or a BOP split (with --frame)")
    p.add_argument("--frame", help="frame id in --dataset")
    p.add_argument("--weights", default="final", help="weight configuration (conf/weights/), default final")
    p.add_argument("--proposals", default="geometric", help="proposer (conf/proposals/), default geometric")
    p.add_argument("--top-k", type=int, default=5, help="ranked candidates to return, each with its pose")
    p.add_argument("--out", type=Path, help="where to write the JSON (default: stdout)")
    p.add_argument("--overlay", type=Path, help="where to write the overlay PNG")
    p.add_argument("overrides", nargs="*", help="Hydra overrides of conf/score.yaml")
    return p


def input_problem(args: argparse.Namespace) -> str | None:
    """What is wrong with the combination of input arguments, or None."""
    loose = (args.color, args.depth, args.intrinsics)
    if args.dataset is not None and (any(x is not None for x in loose) or args.frame is None):
        return "give --dataset DIR --frame ID, or --color, --depth and --intrinsics, not both"
    if args.dataset is None and any(x is None for x in loose):
        return "give --color, --depth and --intrinsics (or --dataset DIR --frame ID)"
    return None


def _same_file(a: Path, b: Path) -> bool:
    """Whether two paths name one file (the same path once resolved, or one file under two names)."""
    if a.resolve() == b.resolve():
        return True
    try:
        return a.samefile(b)
    except OSError:  # either does not exist: two different names
        return False


def output_problem(args: argparse.Namespace) -> str | None:
    """What is wrong with the output paths (module docstring), or None."""
    inputs = [p for p in (args.color, args.depth, args.intrinsics, args.extrinsics) if p is not None]
    outputs = {flag: p for flag, p in (("--out", args.out), ("--overlay", args.overlay)) if p is not None}
    for flag, path in outputs.items():
        taken = next((i for i in inputs if _same_file(path, i)), None)
        if taken is not None:
            return f"{flag} {path} is an input of the command ({taken}): it would be overwritten"
        if args.dataset is not None and args.dataset.resolve() in path.resolve().parents:
            return f"{flag} {path} lies in the --dataset folder {args.dataset}: give a path outside it"
        if path.exists() and not path.is_file():
            return f"{flag} {path} exists and is not a regular file (a folder or a device)"
    if len(outputs) == 2 and _same_file(args.out, args.overlay):
        return f"--out and --overlay name one file ({args.out}): give two"
    if args.overlay is not None and args.overlay.suffix.lower() != ".png":
        return f"--overlay {args.overlay}: the overlay is a PNG, name it .png"
    return None


def write_output(path: Path, data: bytes) -> None:
    """`data` written atomically to `path`; a failure ends the command with one line naming it."""
    try:
        write_atomically(path, data)
    except OSError as error:
        print(f"pick: error: {path}: cannot be written ({error.strerror or error})", file=sys.stderr)
        raise SystemExit(2) from None


def load_frame(args: argparse.Namespace) -> Frame:
    """The frame the arguments name (`input_problem` is None for them)."""
    if args.dataset is not None:
        dataset = open_dataset_folder(args.dataset)
        if args.frame not in dataset.frame_ids:
            raise DatasetError(
                args.dataset,
                f"no frame {args.frame!r} (frames: {', '.join(dataset.frame_ids[:5])}"
                f"{', ...' if len(dataset.frame_ids) > 5 else ''})",
            )
        return dataset.load(args.frame)
    return read_capture_frame(args.color, args.depth, args.intrinsics, args.extrinsics)


def main(argv: list[str]) -> int:
    command = parser()
    args = command.parse_args(argv)
    problem = input_problem(args)
    if problem is None and args.intrinsics is not None and args.extrinsics is None:
        args.extrinsics = extrinsics_beside(args.intrinsics)
        if args.extrinsics is not None:
            print(f"pick: the camera pose is {args.extrinsics} (beside --intrinsics)", file=sys.stderr)
    problem = problem or output_problem(args)
    if problem is not None:
        command.error(problem)  # argparse's usage error: the usage line, the problem, exit status 2
    with bad_input_in_one_line("pick"):
        start = time.perf_counter()
        frame = load_frame(args)
        loaded = time.perf_counter() - start
        config = pick_config(args.weights, args.proposals, [f"pick.top_k={args.top_k}", *args.overrides])
        answer = Picker(config, args.weights)(frame)
    result = answer_json(answer)
    result["timings_s"] = {"load": loaded, **answer.timings_s, "total": loaded + sum(answer.timings_s.values())}
    text = json.dumps(result, indent=1)
    if args.overlay is not None:  # first: the JSON, the answer a cell waits for, is written last
        encoded, png = cv2.imencode(".png", cv2.cvtColor(overlay_image(frame, answer), cv2.COLOR_RGB2BGR))
        assert encoded, "OpenCV could not encode the overlay as PNG"
        write_output(args.overlay, png.tobytes())
    if args.out is None:
        print(text)
    else:
        write_output(args.out, (text + "\n").encode())
    return 0
