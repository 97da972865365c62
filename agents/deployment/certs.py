"""A lab certificate authority and per-host certificates for Zenoh's mutual TLS.

``terresoro certs init DIR`` makes ``DIR/ca.pem`` and ``DIR/ca.key`` (the lab CA; keep the
key on one machine); ``terresoro certs issue DIR HOST [--ip A] [--dns N]`` makes
``DIR/HOST.pem`` and ``DIR/HOST.key``, a certificate whose common name is the host's name
(the identity the router's access-control policy knows it by) and whose subject
alternative names are the addresses others reach it at (a router's certificate must name
the address clients connect to, or they refuse it). Keys are EC P-256 in PKCS#8 PEM, which
Zenoh's rustls reads.

Reading and checking these files (what every process does before a TLS session) is
:mod:`common.tls`; the names it exports are re-exported here for the ``certs`` commands.
"""

from __future__ import annotations

import datetime as dt
import ipaddress
import os
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from common.tls import (
    CertError,
    HostFiles,
    check_certificate,
    describe,
    host_files,
    load_cert,
    load_key,
    utc_now,
)

__all__ = [
    "CertError",
    "HostFiles",
    "init_ca",
    "issue",
    "host_files",
    "check_certificate",
    "describe",
]

CA_DAYS = 3650
HOST_DAYS = 825  # what browsers accept at most; a lab re-issues once in two years


def _write_key(path: Path, key: ec.EllipticCurvePrivateKey) -> None:
    data = key.private_bytes(
        serialization.Encoding.PEM,
        serialization.PrivateFormat.PKCS8,
        serialization.NoEncryption(),
    )
    # Created readable by its owner only (not chmod after the fact).
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(data)


def _write_cert(path: Path, cert: x509.Certificate) -> None:
    path.write_bytes(cert.public_bytes(serialization.Encoding.PEM))


def _name(common_name: str) -> x509.Name:
    return x509.Name(
        [
            x509.NameAttribute(NameOID.ORGANIZATION_NAME, "terresoro lab"),
            x509.NameAttribute(NameOID.COMMON_NAME, common_name),
        ]
    )


def init_ca(folder: str | os.PathLike, name: str = "terresoro lab CA", force: bool = False) -> Path:
    """Make the lab CA in ``folder`` (``ca.pem``, ``ca.key``); refuse to overwrite one."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    cert_path, key_path = folder / "ca.pem", folder / "ca.key"
    if not force and (cert_path.exists() or key_path.exists()):
        raise CertError(
            f"{folder} already holds a CA ({cert_path.name}); every host certificate issued "
            f"from it would stop working if it were replaced (pass --force to do it anyway)"
        )
    key = ec.generate_private_key(ec.SECP256R1())
    now = utc_now()
    cert = (
        x509.CertificateBuilder()
        .subject_name(_name(name))
        .issuer_name(_name(name))
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - dt.timedelta(minutes=5))
        .not_valid_after(now + dt.timedelta(days=CA_DAYS))
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(
            x509.KeyUsage(
                digital_signature=True,
                content_commitment=False,
                key_encipherment=False,
                data_encipherment=False,
                key_agreement=False,
                key_cert_sign=True,
                crl_sign=True,
                encipher_only=False,
                decipher_only=False,
            ),
            critical=True,
        )
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
        .sign(key, hashes.SHA256())
    )
    _write_key(key_path, key)
    _write_cert(cert_path, cert)
    return cert_path


def issue(
    folder: str | os.PathLike,
    host: str,
    *,
    ips: list[str] | tuple[str, ...] = (),
    dns: list[str] | tuple[str, ...] = (),
    days: float = HOST_DAYS,
    not_before: dt.datetime | None = None,
) -> HostFiles:
    """Issue ``folder/HOST.pem`` and ``HOST.key`` from the CA in ``folder``.

    The certificate's common name is ``host``; its alternative names are ``host``, every
    ``dns`` name and every ``ips`` address. It serves both as a server and as a client
    certificate. ``days`` and ``not_before`` exist for tests of expiry.
    """
    if not host or any(c in host for c in "/\\ \t"):
        raise CertError(f"host name {host!r} must be a plain name (letters, digits, '-', '.')")
    folder = Path(folder)
    ca_cert = load_cert(folder / "ca.pem")
    ca_key = load_key(folder / "ca.key")
    sans: list[x509.GeneralName] = [x509.DNSName(host)]
    sans += [x509.DNSName(d) for d in dns if d != host]
    addrs = []
    for a in ips:
        try:
            ip = ipaddress.ip_address(a)
        except ValueError:
            raise CertError(f"--ip {a!r} is not an IP address") from None
        if ip not in addrs:
            addrs.append(ip)
    sans += [x509.IPAddress(ip) for ip in addrs]
    key = ec.generate_private_key(ec.SECP256R1())
    start = not_before or (utc_now() - dt.timedelta(minutes=5))
    cert = (
        x509.CertificateBuilder()
        .subject_name(_name(host))
        .issuer_name(ca_cert.subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(start)
        .not_valid_after(start + dt.timedelta(days=days))
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(x509.SubjectAlternativeName(sans), critical=False)
        .add_extension(
            x509.ExtendedKeyUsage(
                [ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]
            ),
            critical=False,
        )
        .add_extension(
            x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()), critical=False
        )
        .sign(ca_key, hashes.SHA256())
    )
    files = host_files(folder, host)
    _write_key(files.key, key)
    _write_cert(files.cert, cert)
    return files
