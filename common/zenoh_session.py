"""Zenoh sessions for the terresoro bus: configuration, TLS diagnosis, opening.

Never Zenoh's default configuration (multicast scouting onto the host network, a router
listening on every interface): by default every agent is a client of one router at
``tcp/127.0.0.1:7447`` (``terresoro router`` runs one), with multicast scouting off. Clients
retry a lost router every 0.25-1 s, and a reliable message for a vanished host gives up
after 100 ms (README, "Faults"). With ``[bus] certs`` every endpoint is mutual TLS, and a
refused handshake is explained (Zenoh itself says only "unable to connect").
"""

from __future__ import annotations

import os
import re
import socket
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import zenoh

from common import keys as keys_mod
from common import lifecycle

__all__ = [
    "BusConfig",
    "BusError",
    "CONNECT_RETRY",
    "WAIT_BEFORE_CLOSE_US",
    "ZENOH_RUNTIME",
    "ZENOH_STOCK",
    "open_session",
    "tls_settings",
    "zenoh_config",
]

# TERRESORO_ZENOH_STOCK=1 leaves Zenoh's runtime, wait_before_close and connect retry (below)
# as Zenoh ships them: the baseline `benchmarks/network.py --faults` measures ours against.
ZENOH_STOCK = os.environ.get("TERRESORO_ZENOH_STOCK", "") == "1"
# Zenoh reads this when it starts its runtime, on the first session of the process (not at
# import): more receive and network workers than its defaults (2 rx, 1 net). With the
# defaults, closing the link of a host that vanished silently (at its lease expiry) held a
# worker and the links it served (eclipse-zenoh/zenoh#2718, #1101; README, "Faults"). A
# user's own ZENOH_RUNTIME wins.
ZENOH_RUNTIME = "(rx: (worker_threads: 4), net: (worker_threads: 2))"
if not ZENOH_STOCK:
    os.environ.setdefault("ZENOH_RUNTIME", ZENOH_RUNTIME)

_WAIT_BEFORE_CLOSE = "transport/link/tx/queue/congestion_control/block/wait_before_close"
_ZENOH_DEFAULT_WAIT = 5_000_000  # us
WAIT_BEFORE_CLOSE_US = 100_000
CONNECT_RETRY = {"period_init_ms": 250, "period_max_ms": 1000, "period_increase_factor": 2}
# A client waiting for its router (--wait) tries once per WAIT_RETRY_S, each try bounded by
# WAIT_ATTEMPT_MS: Zenoh's own endless wait (connect/timeout_ms -1) blocks in Rust, where
# no Python signal handler runs, so SIGTERM and Ctrl-C went unheard until a router came.
WAIT_RETRY_S = 0.25
WAIT_ATTEMPT_MS = 1000
_log_initialised = False


class BusError(RuntimeError):
    """The bus cannot be opened or used; the text says what to do."""


@dataclass
class BusConfig:
    """How to reach the Zenoh network (the ``[bus]`` section and the shared flags)."""

    mode: str = "client"
    connect: list[str] = field(default_factory=lambda: ["tcp/127.0.0.1:7447"])
    listen: list[str] = field(default_factory=list)
    robot: str = keys_mod.DEFAULT_ROBOT
    multicast_scouting: bool = False
    wait: bool = False
    zenoh_config: str = ""
    certs: str = ""  # folder of ca.pem, HOST.pem, HOST.key: mutual TLS on tls/ endpoints
    host: str = ""  # this host's name ("" = the machine's hostname)

    @property
    def host_name(self) -> str:
        return self.host or socket.gethostname()

    @classmethod
    def from_section(cls, section: Any) -> BusConfig:
        """Build from a :class:`common.config.BusSection` (or anything with its fields)."""
        return cls(
            mode=section.mode,
            connect=list(section.connect),
            listen=list(section.listen),
            robot=section.robot,
            multicast_scouting=section.multicast_scouting,
            wait=section.wait,
            zenoh_config=section.zenoh_config,
            certs=section.certs,
            host=section.host,
        )


def _json(value: Any) -> str:
    import json

    return json.dumps(value)


def zenoh_config(cfg: BusConfig) -> zenoh.Config:
    """The Zenoh configuration of ``cfg``: explicit endpoints, no multicast unless asked."""
    if cfg.mode not in ("client", "peer", "router"):
        raise BusError(f"bus mode {cfg.mode!r} is not one of client, peer, router")
    if cfg.zenoh_config:
        try:
            zc = zenoh.Config.from_file(cfg.zenoh_config)
        except Exception as e:
            raise BusError(f"cannot read Zenoh config file {cfg.zenoh_config}: {e}") from None
    else:
        zc = zenoh.Config()
    zc.insert_json5("mode", _json(cfg.mode))
    connect = list(cfg.connect)
    if cfg.mode == "router" and connect == ["tcp/127.0.0.1:7447"] and not cfg.listen:
        # A router started with defaults listens there rather than connecting to itself.
        connect = []
    zc.insert_json5("connect/endpoints", _json(connect))
    listen = list(cfg.listen)
    if cfg.mode == "router" and not listen:
        listen = ["tcp/127.0.0.1:7447"]
    zc.insert_json5("listen/endpoints", _json(listen))
    zc.insert_json5("scouting/multicast/enabled", _json(bool(cfg.multicast_scouting)))
    if cfg.wait:
        zc.insert_json5("connect/timeout_ms", "-1")
    if cfg.mode == "peer" and not cfg.multicast_scouting:
        # Peers find each other through the listed endpoints and gossip only.
        zc.insert_json5("scouting/gossip/enabled", "true")
    if cfg.certs:
        zc.insert_json5("transport/link/tls", _json(tls_settings(cfg)))
    if not ZENOH_STOCK and zc.get_json("connect/retry") == "null":
        # Zenoh retries a lost router after 1 s, then 2 s, then every 4 s: a host whose link
        # came back waited up to 4 s more. Every 0.25-1 s costs a SYN now and then.
        zc.insert_json5("connect/retry", _json(CONNECT_RETRY))
    if not ZENOH_STOCK and zc.get_json(_WAIT_BEFORE_CLOSE) == str(_ZENOH_DEFAULT_WAIT):
        # A reliable (BLOCK) message for a host that vanished, its queue full, holds the
        # receive thread of the link it came in on: the bus stalls behind one dead host.
        # Give up on that host's link after 100 ms instead of 5 s (README, "Faults").
        zc.insert_json5(_WAIT_BEFORE_CLOSE, str(WAIT_BEFORE_CLOSE_US))
    return zc


def tls_settings(cfg: BusConfig) -> dict[str, Any]:
    """Zenoh's ``transport/link/tls`` for mutual TLS with this host's certificate.

    The same certificate serves listening (routers) and connecting: peers must present a
    certificate of the lab CA (``enable_mtls``), a server's must name the address it is
    reached at (``verify_name_on_connect``), and a link closes when a certificate expires.
    """
    from common import tls as certs

    files = certs.host_files(cfg.certs, cfg.host_name)
    return {
        "root_ca_certificate": str(files.ca),
        "listen_certificate": str(files.cert),
        "listen_private_key": str(files.key),
        "connect_certificate": str(files.cert),
        "connect_private_key": str(files.key),
        "enable_mtls": True,
        "verify_name_on_connect": True,
        "close_link_on_expiration": True,
    }


def _host_origin(cfg: BusConfig) -> str:
    """Where this host's name came from, and how to give another, for a certificate error:
    a user on a machine named otherwise than the deployment's host must see the assumption."""
    if cfg.host:
        return " ([bus] host)"
    return (
        " (this machine's hostname, assumed because [bus] host is not set: set it with "
        "--set bus.host=NAME or [bus] host = NAME in terresoro.toml; issue a certificate "
        "for a host with `terresoro certs issue DIR NAME`)"
    )


def _check_tls(cfg: BusConfig) -> None:
    """Refuse, with the reason, what the TLS handshake would refuse without saying why."""
    endpoints = [*cfg.connect, *cfg.listen]
    tls = [e for e in endpoints if e.startswith("tls/")]
    if tls and not cfg.certs:
        raise BusError(
            f"{tls[0]} is a TLS endpoint but no certificates are configured: set "
            f"[bus] certs = DIR (made with `terresoro certs init/issue`)"
        )
    if not cfg.certs:
        return
    from common import tls as certs

    try:
        certs.check_certificate(certs.host_files(cfg.certs, cfg.host_name), cfg.host_name)
    except certs.CertError as e:
        raise BusError(f"host {cfg.host_name!r}{_host_origin(cfg)}: {e}") from None
    plain = [e for e in endpoints if not e.startswith("tls/")]
    if plain:
        raise BusError(
            f"[bus] certs is set (mutual TLS) but {plain[0]} is not a tls/ endpoint; "
            f"use tls/{plain[0].partition('/')[2]}"
        )


def _address(endpoint: str) -> tuple[str, str]:
    """``(host, port)`` of a ``proto/host:port[#options]`` endpoint (IPv6 brackets off)."""
    host, _, port = endpoint.partition("/")[2].split("#")[0].rpartition(":")
    return host.strip("[]"), port


def _lab_handshake(cfg: BusConfig, endpoint: str):
    """A TLS connection of Python's own to ``endpoint``, trusting the lab CA only and
    offering this host's certificate (a context manager; raises ssl and OS errors)."""
    import ssl

    from common import tls as certs

    host, port = _address(endpoint)
    files = certs.host_files(cfg.certs, cfg.host_name)
    ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT)
    ctx.load_verify_locations(str(files.ca))
    ctx.load_cert_chain(str(files.cert), str(files.key))
    raw = socket.create_connection((host, int(port)), timeout=2.0)
    try:
        return ctx.wrap_socket(raw, server_hostname=host)
    except BaseException:
        raw.close()
        raise


def _tls_reason(cfg: BusConfig, endpoint: str) -> str:
    """Why a TLS connection to ``endpoint`` fails, found by a handshake of Python's own
    (Zenoh says only "unable to connect"); "" when it succeeds or tells nothing."""
    import ssl

    try:
        with _lab_handshake(cfg, endpoint) as s:
            s.settimeout(1.0)
            try:
                s.recv(1)  # TLS 1.3: the server's verdict on our certificate comes now
            except TimeoutError:
                return ""
    except ssl.SSLCertVerificationError as e:
        return f"the router's certificate was refused: {e.verify_message}"
    except ssl.SSLError as e:
        text = (e.reason or str(e)).lower().replace("_", " ")
        return f"the router refused this host's certificate ({text})"
    except (OSError, ValueError):
        return ""
    return ""


#: In a certs folder: the serial numbers of revoked certificates, one hexadecimal number a
#: line (``#`` comments), written by ``terresoro up`` from the deployment file's
#: ``[security] revoked = ["serial:HEX"]`` (:func:`agents.deployment.certs.write_revoked`).
REVOKED_SERIALS = "revoked-serials.txt"


def parse_serial(text: str) -> int:
    """A certificate serial number written in hexadecimal (``serial:`` and ``0x`` prefixes
    and ``:`` separators allowed, as ``openssl`` prints them); ValueError if it is not."""
    t = str(text).strip().lower().removeprefix("serial:").strip().removeprefix("0x")
    t = t.replace(":", "")
    if not t or any(c not in "0123456789abcdef" for c in t):
        raise ValueError(f"{text!r} is not a serial number in hexadecimal (e.g. serial:1f2e...)")
    return int(t, 16)


def revoked_serials(certs_dir: str | os.PathLike) -> set[int]:
    """The revoked serials of the certs folder's :data:`REVOKED_SERIALS` (none without it);
    a bad line is refused naming the file and the line."""
    path = Path(certs_dir) / REVOKED_SERIALS
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except FileNotFoundError:
        return set()
    except OSError as e:
        raise BusError(f"cannot read {path}: {e.strerror or e}") from None
    out = set()
    for n, line in enumerate(lines, 1):
        text = line.partition("#")[0].strip()
        if text:
            try:
                out.add(parse_serial(text))
            except ValueError as e:
                raise BusError(f"{path}, line {n}: {e}") from None
    return out


def _router_certificate(cfg: BusConfig, endpoint: str) -> tuple[str, int | None]:
    """Why the router at ``endpoint`` is not one of the lab's ("" when it is, or when it
    cannot be reached now), and its certificate's serial number (None: no handshake).
    Zenoh's TLS client trusts the public web CAs (webpki roots) besides
    ``root_ca_certificate``, with no setting to stop it (1.10), and reads no revocation
    list; so before Zenoh connects, a handshake of Python's own, trusting the lab CA only,
    checks the router's certificate (its chain and the name or address dialled) and hands
    its serial to the revocation check."""
    import ssl

    from cryptography import x509

    try:
        with _lab_handshake(cfg, endpoint) as s:
            der = s.getpeercert(binary_form=True)
            return "", x509.load_der_x509_certificate(der).serial_number if der else None
    except ssl.SSLCertVerificationError as e:
        return e.verify_message or str(e), None
    except (OSError, ValueError):
        return "", None  # not reachable now, or refused for another reason: Zenoh will say


def _speaks_tls(endpoint: str) -> bool:
    """Whether what listens at a ``tcp/`` endpoint answers a TLS hello (a TLS router that a
    plain client was pointed at): a server hello (then perhaps an alert for the missing client
    certificate) is TLS; a closed connection or bytes that are no TLS record are not."""
    import ssl

    host, port = _address(endpoint)
    ctx = ssl.create_default_context()
    ctx.check_hostname = False
    ctx.verify_mode = ssl.CERT_NONE
    try:
        with socket.create_connection((host, int(port)), timeout=1.0) as raw:
            with ctx.wrap_socket(raw, server_hostname=host or None):
                return True
    except ssl.SSLError as e:
        return "alert" in str(e).lower() or "certificate" in str(e).lower()
    except (OSError, ValueError):
        return False


def _zenoh_text(e: Exception) -> str:
    # Zenoh appends the Rust source location; users need the sentence only.
    return re.sub(r"\s+at /\S+\.rs:\d+\.?", "", str(e)).rstrip(". ")


def _open_waiting(cfg: BusConfig) -> zenoh.Session:
    """A client session once a router answers (``--wait``), saying once on stderr what it
    waits for. A stop asked for meanwhile (SIGINT/SIGTERM through
    :func:`common.lifecycle.install_stop_handlers`, else Ctrl-C's KeyboardInterrupt) ends
    the wait with :class:`common.lifecycle.Interrupted`."""
    eps = ", ".join(cfg.connect) or "(none)"
    zc_cfg = replace(cfg, wait=False)
    stop = lifecycle.current_stop()
    announced = False
    while True:
        if stop is not None and stop.is_set():
            raise lifecycle.Interrupted(lifecycle.stop_signal(), f"waiting for the router at {eps}")
        zc = zenoh_config(zc_cfg)
        zc.insert_json5("connect/timeout_ms", str(WAIT_ATTEMPT_MS))
        try:
            session = zenoh.open(zc)
        except zenoh.ZError as e:
            tls = [ep for ep in cfg.connect if ep.startswith("tcp/") and _speaks_tls(ep)]
            if tls:  # waiting would never end: the client speaks the wrong protocol
                raise BusError(
                    f"the router at {tls[0]} speaks TLS, not plain tcp: connect with "
                    f"tls/{tls[0].partition('/')[2]} and this host's certificates "
                    f"([bus] certs = DIR, made with `terresoro certs init/issue`)"
                ) from None
            if not announced:
                why = ""
                if cfg.certs:
                    why = next(filter(None, (_tls_reason(cfg, ep) for ep in cfg.connect)), "")
                text = _zenoh_text(e)
                # "Unable to connect to any of [Single(tcp/...)]. Timeout!" says only that.
                why = why or ("nothing answers there yet" if "nable to connect" in text else text)
                print(
                    f"terresoro: waiting for the router at {eps} ({why}); start it with "
                    f"`terresoro router --listen {cfg.connect[0] if cfg.connect else ''}`, "
                    f"or stop with Ctrl-C",
                    file=sys.stderr,
                    flush=True,
                )
                announced = True
            if stop is not None:
                stop.wait(WAIT_RETRY_S)
            else:
                time.sleep(WAIT_RETRY_S)
            continue
        if announced:
            print(f"terresoro: connected to the router at {eps}", file=sys.stderr, flush=True)
        return session


def open_session(cfg: BusConfig) -> zenoh.Session:
    """Open a Zenoh session; raise :class:`BusError` with guidance when nothing answers.

    With ``cfg.wait`` a client waits for its router instead, interruptibly
    (:func:`_open_waiting`)."""
    global _log_initialised
    if not _log_initialised:
        # Zenoh's own warnings (reconnect attempts) are noise for our users; errors stay.
        zenoh.init_log_from_env_or("error")
        _log_initialised = True
    _check_tls(cfg)
    if cfg.certs:
        revoked = revoked_serials(cfg.certs)
        for ep in [e for e in cfg.connect if e.startswith("tls/")]:
            why, serial = _router_certificate(cfg, ep)
            if why:
                raise BusError(
                    f"the router's certificate was refused: {why} (the router at {ep} is "
                    f"not the lab's; terresoro trusts only the lab CA, {cfg.certs}/ca.pem)"
                )
            if serial is not None and serial in revoked:
                raise BusError(
                    f"the router at {ep} presents a revoked certificate (serial {serial:x}, "
                    f"listed in {Path(cfg.certs) / REVOKED_SERIALS}): refused"
                )
    if cfg.wait and cfg.mode == "client":
        return _open_waiting(cfg)
    zc = zenoh_config(cfg)
    try:
        return zenoh.open(zc)
    except zenoh.ZError as e:
        text = _zenoh_text(e)
        if cfg.certs and cfg.connect:
            why = next(filter(None, (_tls_reason(cfg, ep) for ep in cfg.connect)), "")
            if why:
                text = f"{text} ({why})"
        tls = [ep for ep in cfg.connect if ep.startswith("tcp/") and _speaks_tls(ep)]
        if tls:
            raise BusError(
                f"the router at {tls[0]} speaks TLS, not plain tcp: connect with "
                f"tls/{tls[0].partition('/')[2]} and this host's certificates ([bus] certs = "
                f"DIR, made with `terresoro certs init/issue`)"
            ) from None
        if cfg.mode == "client" or "connect" in text.lower():
            eps = ", ".join(cfg.connect) or "(none)"
            first = cfg.connect[0] if cfg.connect else "tcp/127.0.0.1:7447"
            raise BusError(
                f"cannot reach a Zenoh router at {eps}: {text}. Start one with "
                f"`terresoro router --listen {first}` (on that host), or pass --wait to wait "
                f"for it."
            ) from None
        if "listen" in text.lower() or "address" in text.lower() or "bind" in text.lower():
            raise BusError(
                f"cannot listen on {', '.join(cfg.listen) or 'the default endpoint'}: {text} "
                f"(is another router already running there?)"
            ) from None
        raise BusError(f"cannot open a Zenoh session ({cfg.mode}): {text}") from None
