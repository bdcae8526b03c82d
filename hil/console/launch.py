"""Starting a console beside a run: the host's link, ``console.json`` in the run directory
(what ``hil console --attach RUN`` reads) and, with ``--console``, the web server as its own
process."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from contextlib import contextmanager
from pathlib import Path

from hil.console.link import HostLink
from hil.errors import ConfigError
from hil.profiles import resolve
from hil.results import run_directory

INFO = "console.json"


def add_console_arguments(p) -> None:
    p.add_argument("--console", action="store_true",
                   help="serve the operator console (a local web page) during the run")
    p.add_argument("--console-bind", default="127.0.0.1", metavar="ADDR",
                   help="the console's address (default 127.0.0.1; another needs the token "
                        "printed at start)")
    p.add_argument("--console-port", type=int, default=0, metavar="PORT",
                   help="the console's TCP port (default: any free one)")


def console_from_args(args, out: Path, bus: str | dict, inject: bool):
    from hil.host.config import mapping_path
    mapping = mapping_path(getattr(args, "mapping", None), resolve(args.host, ""))
    return console_for_run(out, bus=bus, inject=inject, host_profile=args.host,
                           serve=args.console, bind=args.console_bind, port=args.console_port,
                           mapping=str(mapping.resolve()))


@contextmanager
def console_for_run(out: Path, *, bus: str | dict, inject: bool, host_profile: str, serve: bool,
                    bind: str = "127.0.0.1", port: int = 0, mapping: str | None = None):
    """The host's link for the block, and the server started when ``serve``."""
    run_directory(out)
    if not 0 <= port <= 65535:
        raise ConfigError("command line", "--console-port", f"expected 0 to 65535, got {port}")
    link = HostLink()
    # the bus as enps_drivers.bus.bus_settings gave it: the server opens its own handle on it
    info = {"host_port": link.port, "bus": bus, "inject": inject,
            "host_profile": str(resolve(host_profile, "")), "pid": os.getpid(),
            "mapping": mapping}       # the protocol its ESTOP goes out in (None: the bench's)
    try:
        (out / INFO).write_text(json.dumps(info, indent=1, default=str) + "\n", encoding="utf-8")
    except OSError as exc:
        link.close()
        raise ConfigError(out, "--out", f"cannot write the run directory: {exc.strerror or exc}") from None
    proc = start_server(out, bind, port) if serve else None
    try:
        yield link
    finally:
        link.close()
        if proc is not None:
            proc.terminate()
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()


def read_info(run: Path) -> dict:
    try:
        return json.loads((run / INFO).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(run, None, f"no {INFO}: not the directory of a run started by "
                                     "hil run or hil demo") from None
    except (OSError, ValueError) as exc:
        raise ConfigError(run / INFO, None, f"unreadable: {exc}") from None


def start_server(run: Path, bind: str, port: int) -> subprocess.Popen:
    """The server process on ``run``'s host; returns once it serves and has printed its URL."""
    cmd = [sys.executable, "-m", "hil.console.server", str(run), "--bind", bind,
           "--port", str(port)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
    line = proc.stdout.readline().strip()
    if proc.poll() is not None or "http" not in line:
        raise ConfigError("--console", None, f"the console did not start: {line or 'no output'}")
    print(line, flush=True)
    return proc
