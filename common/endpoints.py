"""zenoh endpoints checked before any connection is tried: ``tcp/127.0.0.1:7447``, ``tls/[::1]:7447``.

A wrong endpoint (``udpp/...``, ``tcp/localhost`` without a port) would otherwise make a client retry in
silence for its whole connect timeout and then blame the router.
"""

from __future__ import annotations

# Protocols whose address is host:port, and those whose address is a path or device name.
IP_PROTOCOLS = ("tcp", "udp", "tls", "quic", "ws")
PATH_PROTOCOLS = ("unixsock-stream", "unixpipe", "serial", "vsock")
EXAMPLE = "tcp/127.0.0.1:7447"


def endpoint_problem(endpoint: str, listen: bool = False) -> str | None:
    """What is wrong with a zenoh endpoint, in one sentence with the way out; None when it is well formed.

    A listening endpoint may ask for port 0 (any free port).
    """
    protocol, slash, rest = endpoint.partition("/")
    address = rest.split("?", 1)[0].split("#", 1)[0]  # zenoh's metadata and config suffixes
    known = (*IP_PROTOCOLS, *PATH_PROTOCOLS)
    if not slash or protocol not in known:
        return (f"{endpoint!r} is not a zenoh endpoint: the protocol must be one of {', '.join(known)} "
                f"(like {EXAMPLE})")
    if protocol in PATH_PROTOCOLS:
        return None if address else f"{endpoint!r} has no address after {protocol}/"
    host, colon, port = address.rpartition(":")
    if not colon or not host or host == "[]":
        return f"{endpoint!r} has no port: write it as {protocol}/HOST:PORT (like {EXAMPLE})"
    if not port.isdigit() or not (0 if listen else 1) <= int(port) <= 65535:
        return f"{endpoint!r}: port {port!r} must be a number from 1 to 65535"
    return None
