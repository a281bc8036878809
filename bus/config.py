"""Zenoh session configuration built in one place from the flags every geobdi command shares."""

from __future__ import annotations

import argparse
import json
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import zenoh

from bus.errors import BusConfigError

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
    """Add --connect/--listen/--zenoh-config/--cell, the same on every command."""
    g = parser.add_argument_group("bus")
    g.add_argument("--connect", "-e", action="append", default=[], metavar="ENDPOINT",
                   help=f"Zenoh endpoint to connect to, repeatable (default {DEFAULT_ENDPOINT}, env {ENDPOINT_ENV})")
    g.add_argument("--listen", "-l", action="append", default=[], metavar="ENDPOINT",
                   help="Zenoh endpoint to listen on, repeatable")
    g.add_argument("--zenoh-config", type=Path, default=None, metavar="FILE.json5",
                   help="a Zenoh JSON5 config file; the flags above are applied on top of it")
    g.add_argument("--mode", choices=("client", "peer"), default="client",
                   help="client: all traffic through the router (default); peer: also talk directly to the other "
                        "peers (lower latency; listens on tcp/127.0.0.1:0 unless --listen is given)")
    g.add_argument("--cell", default=None,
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
    """A zenoh.Config for `mode` (default options.mode: "client", "peer" or "router") with multicast scouting off."""
    mode = mode or options.mode
    if options.zenoh_config is not None:
        try:
            conf = zenoh.Config.from_file(str(options.zenoh_config))
        except Exception as exc:  # zenoh raises ZError with its own text
            raise BusConfigError(f"{options.zenoh_config}: not a usable Zenoh config: {exc}") from exc
    else:
        conf = zenoh.Config()
    connect = list(options.connect)
    if not connect and mode != "router" and options.zenoh_config is None:
        connect = [os.environ.get(ENDPOINT_ENV, DEFAULT_ENDPOINT)]
    _insert(conf, "mode", json.dumps(mode))
    _insert(conf, "scouting/multicast/enabled", "false")
    if connect:
        _insert(conf, "connect/endpoints", json.dumps(connect))
    if options.listen:
        _insert(conf, "listen/endpoints", json.dumps(list(options.listen)))
    elif mode == "client":
        _insert(conf, "listen/endpoints", "[]")
    elif mode == "peer":
        # Other peers learn this endpoint from the router (gossip) and connect to it directly.
        _insert(conf, "listen/endpoints", '["tcp/127.0.0.1:0"]')
    for key, value in options.extra.items():
        _insert(conf, key, value)
    return conf


def router_config(listen: Sequence[str], options: BusOptions | None = None) -> zenoh.Config:
    """Config of a router listening on `listen` (default the well-known endpoint)."""
    base = options or BusOptions()
    opts = BusOptions(cell=base.cell, connect=base.connect, listen=tuple(listen) or (DEFAULT_ENDPOINT,),
                      zenoh_config=base.zenoh_config, mode="router", extra=base.extra)
    return build_config(opts, mode="router")


def _insert(conf: zenoh.Config, key: str, value: str) -> None:
    try:
        conf.insert_json5(key, value)
    except Exception as exc:
        raise BusConfigError(f"zenoh config {key} = {value}: {exc}") from exc
