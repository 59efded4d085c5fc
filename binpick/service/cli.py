"""`python -m binpick serve`: the pick service (binpick/service/app.py) on one warm picker.

    python -m binpick serve [--weights final] [--proposals geometric] [--host 127.0.0.1]
        [--port 8000] [--max-upload-mb 64] [--kept-answers 20] [Hydra overrides, e.g. pick.top_k=3]

The picker's configuration is the pick command's (conf/score.yaml with `weights`,
`proposals` and the overrides). It listens on 127.0.0.1 unless `--host` says otherwise; on
any other address it needs a token, read from the environment variable BINPICK_SERVE_TOKEN
(then every request must send `Authorization: Bearer <token>`), and refuses to start without
one. A token set on 127.0.0.1 is required there too. A configuration error ends it in one line
before it listens (exit status 2).
"""

import argparse
import ipaddress
import os
import sys

import uvicorn

from binpick.core.compose import bad_input_in_one_line
from binpick.picking.picker import Picker, pick_config
from binpick.service.app import create_app, limit_malloc_arenas

TOKEN_VARIABLE = "BINPICK_SERVE_TOKEN"
MIN_TOKEN_LENGTH = 16


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m binpick serve", description="The pick service over HTTP.")
    p.add_argument("--weights", default="final", help="weight configuration (conf/weights/), default final")
    p.add_argument("--proposals", default="geometric", help="proposer (conf/proposals/), default geometric")
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (another than loopback needs a token)")
    p.add_argument("--port", type=int, default=8000, help="TCP port, default 8000")
    p.add_argument("--max-upload-mb", type=float, default=64.0, help="largest request body, MB (default 64)")
    p.add_argument("--kept-answers", type=int, default=20, help="answers the web view keeps (default 20)")
    p.add_argument("overrides", nargs="*", help="Hydra overrides of conf/score.yaml")
    return p


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:  # a host name
        return False


def main(argv: list[str]) -> int:
    command = parser()
    args = command.parse_args(argv)
    token = os.environ.get(TOKEN_VARIABLE) or None
    if token is None and not is_loopback(args.host):
        command.error(f"--host {args.host} is not loopback: set a token in {TOKEN_VARIABLE} (every client sends it)")
    if token is not None and len(token) < MIN_TOKEN_LENGTH:
        command.error(
            f"{TOKEN_VARIABLE} is {len(token)} characters: give at least {MIN_TOKEN_LENGTH} (e.g. openssl rand -hex 16)"
        )
    if not 1 <= args.kept_answers <= 1000 or args.max_upload_mb <= 0:
        command.error("--kept-answers must be 1-1000 and --max-upload-mb > 0")
    limit_malloc_arenas()
    with bad_input_in_one_line("serve"):
        picker = Picker(pick_config(args.weights, args.proposals, args.overrides), args.weights)
    app = create_app(picker, token, int(args.max_upload_mb * 2**20), args.kept_answers)
    print(f"serve: {args.weights} / {args.proposals} on http://{args.host}:{args.port}/", file=sys.stderr, flush=True)
    uvicorn.run(app, host=args.host, port=args.port, log_level="warning")
    return 0
