"""Zenoh session configuration built in one place from the flags every geobdi command shares."""

from __future__ import annotations

import argparse
import json
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import zenoh

from bus import flags
from bus.errors import BusConfigError, zenoh_text

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
DEFAULT_CELL = "hinge"
CELL_ENV = "GEOBDI_CELL"
ENDPOINT_ENV = "GEOBDI_CONNECT"


@dataclass(frozen=True, slots=True)
class BusOptions:
    """Where a process finds the bus and which cell it belongs to."""

    cell: str = DEFAULT_CELL
    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ()
    zenoh_config: Path | None = None
    mode: str = "client"                                  # "client" (through the router) or "peer"
    extra: dict[str, str] = field(default_factory=dict)  # json5 key path -> json5 value, applied last


def add_config_arguments(parser: argparse.ArgumentParser) -> None:
    """Add --connect/--listen/--zenoh-config/--mode/--cell, the same on every command, checked at parse time."""
    g = parser.add_argument_group("bus")
    g.add_argument("--connect", "-e", action="append", default=[], metavar="ENDPOINT", type=flags.endpoint,
                   help=f"Zenoh endpoint to connect to, repeatable (default: the config file's, else "
                        f"{DEFAULT_ENDPOINT}, env {ENDPOINT_ENV})")
    g.add_argument("--listen", "-l", action="append", default=[], metavar="ENDPOINT", type=flags.endpoint,
                   help="Zenoh endpoint to listen on, repeatable (default: the config file's)")
    g.add_argument("--zenoh-config", type=flags.existing_file, default=None, metavar="FILE.json5",
                   help="a Zenoh JSON5 config file; its endpoints hold unless --connect/--listen are given")
    g.add_argument("--mode", choices=("client", "peer"), default="client",
                   help="client: all traffic through the router (default); peer: also talk directly to the other "
                        "peers (lower latency; listens on tcp/127.0.0.1:0 unless --listen is given)")
    g.add_argument("--cell", default=None, type=flags.cell_id,
                   help=f"cell id that partitions the keys (default {DEFAULT_CELL}, env {CELL_ENV})")


def options_from_args(args: argparse.Namespace) -> BusOptions:
    """The BusOptions that the shared flags describe."""
    cell = args.cell or os.environ.get(CELL_ENV) or DEFAULT_CELL
    validate_cell(cell)
    return BusOptions(cell=cell, connect=tuple(args.connect), listen=tuple(args.listen),
                      zenoh_config=args.zenoh_config, mode=getattr(args, "mode", "client"))


def validate_cell(cell: str) -> str:
    """A cell id is one key segment: no '/', '*', '$', '?', '#', no leading '@', not empty."""
    if not cell or any(c in cell for c in "/*$?#") or cell.startswith("@"):
        raise BusConfigError(f"bad cell id {cell!r}: it must be one key segment (no / * $ ? #, no leading @)")
    return cell


def build_config(options: BusOptions, mode: str | None = None) -> zenoh.Config:
    """A zenoh.Config for `mode` (default options.mode: "client", "peer" or "router") with multicast scouting off.

    Endpoints: the flags (options.connect / options.listen) win; without them, those the config file
    sets hold; without either, a client or peer connects to $GEOBDI_CONNECT or the default endpoint,
    a router listens on the default endpoint, a peer on tcp/127.0.0.1:0 and a client nowhere.
    """
    mode = mode or options.mode
    if options.zenoh_config is not None:
        try:
            conf = zenoh.Config.from_file(str(options.zenoh_config))
        except Exception as exc:  # zenoh raises ZError with its own text
            raise BusConfigError(f"{options.zenoh_config}: not a usable Zenoh config: "
                                 f"{zenoh_text(str(exc))}") from None
        file_connect = file_endpoints(conf, "connect/endpoints", mode)
        file_listen = file_endpoints(conf, "listen/endpoints", mode)
    else:
        conf = zenoh.Config()
        file_connect, file_listen = [], []
    connect = list(options.connect) or file_connect
    if not connect and mode != "router":
        connect = [os.environ.get(ENDPOINT_ENV, DEFAULT_ENDPOINT)]
    listen = list(options.listen) or file_listen
    if not listen:
        # Other peers learn a peer's endpoint from the router (gossip) and connect to it directly.
        listen = {"router": [DEFAULT_ENDPOINT], "peer": ["tcp/127.0.0.1:0"]}.get(mode, [])
    _insert(conf, "mode", json.dumps(mode))
    _insert(conf, "scouting/multicast/enabled", "false")
    _insert(conf, "connect/endpoints", json.dumps(connect))
    _insert(conf, "listen/endpoints", json.dumps(listen))
    for key, value in options.extra.items():
        _insert(conf, key, value)
    return conf


def file_endpoints(conf: zenoh.Config, key: str, mode: str) -> list[str]:
    """The endpoints a loaded config file sets under `key` for `mode`; [] when it leaves Zenoh's default.

    Zenoh's own default is a per-mode map (listen: router on tcp/[::]:7447, peer on tcp/[::]:0); a
    file that does not set the key keeps exactly that value, so it reads as "not set" here.
    """
    value = json.loads(conf.get_json(key))
    if value == json.loads(zenoh.Config().get_json(key)):
        return []
    if isinstance(value, dict):
        value = value.get(mode, [])
    return [str(v) for v in value] if isinstance(value, list) else []


def endpoints_of(conf: zenoh.Config, key: str) -> tuple[str, ...]:
    """The endpoints a built config holds under `key` (`connect/endpoints` or `listen/endpoints`)."""
    try:
        value = json.loads(conf.get_json(key))
    except Exception:
        return ()
    if isinstance(value, dict):
        mode = json.loads(conf.get_json("mode")) or "peer"
        value = value.get(mode, [])
    return tuple(str(v) for v in value) if isinstance(value, list) else ()


def router_config(listen: Sequence[str] = (), options: BusOptions | None = None) -> zenoh.Config:
    """Config of a router: it listens on `listen`, else on options.listen, else on the config file's
    endpoints, else on the well-known endpoint."""
    base = options or BusOptions()
    opts = BusOptions(cell=base.cell, connect=base.connect, listen=tuple(listen) or base.listen,
                      zenoh_config=base.zenoh_config, mode="router", extra=base.extra)
    return build_config(opts, mode="router")


def _insert(conf: zenoh.Config, key: str, value: str) -> None:
    try:
        conf.insert_json5(key, value)
    except Exception as exc:
        raise BusConfigError(f"zenoh config {key} = {value}: {zenoh_text(str(exc))}") from None
