"""argparse `type=` checkers of the bus flags every command shares (--connect, --listen, --zenoh-config, --cell).

They live in the bus, beside `bus.config.add_config_arguments` that uses them, so that the bus imports
nothing from the CLI; `geobdi.argtypes` re-exports them with the checkers of the other flags. Light:
no Zenoh import, so checking flags stays fast.
"""

from __future__ import annotations

import re
from argparse import ArgumentTypeError
from pathlib import Path

PROTOCOLS_WITH_PORT = ("tcp", "udp", "tls", "quic", "ws")

_ENDPOINT = re.compile(r"^(?P<proto>[A-Za-z][A-Za-z0-9+-]*)/(?P<address>[^?#]+)(\?[^#]*)?(#.*)?$")


def endpoint(text: str) -> str:
    """A Zenoh endpoint `<protocol>/<address>`; for tcp, udp, tls, quic and ws the address is HOST:PORT."""
    m = _ENDPOINT.match(text)
    if m is None:
        raise ArgumentTypeError(f"bad endpoint {text!r}: expected <protocol>/<address>, e.g. tcp/127.0.0.1:7447")
    if m["proto"] in PROTOCOLS_WITH_PORT:
        host, sep, port_text = m["address"].rpartition(":")
        if not sep or not host or not port_text.isdigit() or int(port_text) > 65535:
            raise ArgumentTypeError(f"bad endpoint {text!r}: expected {m['proto']}/HOST:PORT with a port "
                                    f"from 0 to 65535, e.g. {m['proto']}/127.0.0.1:7447")
    return text


def existing_file(text: str) -> Path:
    """A file that exists (not a directory)."""
    path = Path(text)
    if path.is_dir():
        raise ArgumentTypeError(f"{text}: is a directory, expected a file")
    if not path.is_file():
        raise ArgumentTypeError(f"{text}: no such file")
    return path


def cell_id(text: str) -> str:
    """A cell id: one key segment (bus.config.validate_cell)."""
    from bus.config import validate_cell
    from bus.errors import BusConfigError

    try:
        return validate_cell(text)
    except BusConfigError as exc:
        raise ArgumentTypeError(str(exc)) from None
