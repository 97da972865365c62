"""Reading and checking the lab's TLS files: what every process runs before a TLS session.

:func:`check_certificate` refuses an expired certificate, one from another CA or one issued
for another host with a sentence saying which, before Zenoh's handshake fails with a generic
error. Making certificates (the lab CA, host certificates) is the deployment's job
(:mod:`agents.deployment.certs`); this module only reads them, so the bus can check its own
files without importing an application.
"""

from __future__ import annotations

import datetime as dt
import os
from dataclasses import dataclass
from pathlib import Path

from cryptography import x509
from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import serialization
from cryptography.x509.oid import NameOID

__all__ = ["CertError", "HostFiles", "host_files", "check_certificate", "common_name", "describe"]


class CertError(ValueError):
    """A certificate that cannot be made or used; the text names the file and the reason."""


@dataclass(frozen=True)
class HostFiles:
    """The files one host needs: the lab CA and its own certificate and key."""

    ca: Path
    cert: Path
    key: Path


def utc_now() -> dt.datetime:
    return dt.datetime.now(dt.UTC)


def load_cert(path: Path) -> x509.Certificate:
    try:
        return x509.load_pem_x509_certificate(Path(path).read_bytes())
    except FileNotFoundError:
        raise CertError(f"certificate {path} does not exist") from None
    except (OSError, ValueError) as e:
        raise CertError(f"certificate {path} cannot be read: {e}") from None


def load_key(path: Path):
    try:
        return serialization.load_pem_private_key(Path(path).read_bytes(), password=None)
    except FileNotFoundError:
        raise CertError(f"key {path} does not exist") from None
    except (OSError, ValueError, TypeError) as e:
        raise CertError(f"key {path} cannot be read: {e}") from None


def host_files(folder: str | os.PathLike, host: str) -> HostFiles:
    """Where ``host``'s files are in ``folder`` (``ca.pem``, ``HOST.pem``, ``HOST.key``)."""
    folder = Path(folder)
    return HostFiles(folder / "ca.pem", folder / f"{host}.pem", folder / f"{host}.key")


def check_certificate(files: HostFiles, host: str | None = None) -> x509.Certificate:
    """Refuse a certificate Zenoh's handshake would refuse, saying why (raises CertError).

    Checks: the files exist and parse; the key belongs to the certificate; the lab CA
    signed it; it is valid now (not expired, not yet valid); and, with ``host``, it was
    issued for that host (its common name).
    """
    ca = load_cert(files.ca)
    cert = load_cert(files.cert)
    key = load_key(files.key)
    pub = serialization.PublicFormat.SubjectPublicKeyInfo
    if key.public_key().public_bytes(
        serialization.Encoding.DER, pub
    ) != cert.public_key().public_bytes(serialization.Encoding.DER, pub):
        raise CertError(f"key {files.key} does not belong to certificate {files.cert}")
    try:
        cert.verify_directly_issued_by(ca)
    except (ValueError, TypeError, InvalidSignature):
        raise CertError(
            f"certificate {files.cert} was not issued by the lab CA {files.ca} "
            f"(issuer: {cert.issuer.rfc4514_string()}); issue it again with "
            f"`terresoro certs issue`"
        ) from None
    now = utc_now()
    if now > cert.not_valid_after_utc:
        raise CertError(
            f"certificate {files.cert} expired on {cert.not_valid_after_utc:%Y-%m-%d %H:%M} UTC; "
            f"issue a new one with `terresoro certs issue`"
        )
    if now < cert.not_valid_before_utc:
        raise CertError(
            f"certificate {files.cert} is not valid before "
            f"{cert.not_valid_before_utc:%Y-%m-%d %H:%M} UTC (is this machine's clock right?)"
        )
    if host is not None:
        cn = common_name(cert)
        if cn != host:
            raise CertError(
                f"certificate {files.cert} was issued for host {cn!r}, not {host!r}; "
                f"issue one for it with `terresoro certs issue DIR {host}`"
            )
    return cert


def common_name(cert: x509.Certificate) -> str:
    attrs = cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)
    return str(attrs[0].value) if attrs else ""


def describe(path: str | os.PathLike) -> str:
    """One line about a certificate: common name, addresses, validity."""
    cert = load_cert(Path(path))
    try:
        san = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
        names = [str(n) for n in san.get_values_for_type(x509.DNSName)]
        names += [str(n) for n in san.get_values_for_type(x509.IPAddress)]
    except x509.ExtensionNotFound:
        names = []
    return (
        f"{path}: {common_name(cert)!r}"
        + (f" ({', '.join(names)})" if names else "")
        + f", valid {cert.not_valid_before_utc:%Y-%m-%d} to {cert.not_valid_after_utc:%Y-%m-%d}"
    )
