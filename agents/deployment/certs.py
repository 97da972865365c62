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
    common_name,
    describe,
    host_files,
    load_cert,
    load_key,
    utc_now,
)

__all__ = [
    "revoked_serials_of",
    "write_revoked",
    "serial_of",
    "CertError",
    "HostFiles",
    "init_ca",
    "issue",
    "renew",
    "request",
    "sign",
    "install",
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


def _sans(host: str, ips, dns) -> list[x509.GeneralName]:
    sans: list[x509.GeneralName] = [x509.DNSName(host)]
    sans += [x509.DNSName(d) for d in dict.fromkeys(dns) if d != host]
    addrs = []
    for a in ips:
        try:
            ip = ipaddress.ip_address(a)
        except ValueError:
            raise CertError(f"--ip {a!r} is not an IP address") from None
        if ip not in addrs:
            addrs.append(ip)
    return sans + [x509.IPAddress(ip) for ip in addrs]


def _check_name(host: str) -> None:
    if not host or any(c in host for c in "/\\ \t") or host.startswith("."):
        raise CertError(f"host name {host!r} must be a plain name (letters, digits, '-', '.')")


def _sign(folder: Path, host: str, public_key, sans, days: float, not_before) -> x509.Certificate:
    """A host certificate for ``public_key``, signed by the CA in ``folder``."""
    ca_cert = load_cert(folder / "ca.pem")
    ca_key = load_key(folder / "ca.key")
    start = not_before or (utc_now() - dt.timedelta(minutes=5))
    return (
        x509.CertificateBuilder()
        .subject_name(_name(host))
        .issuer_name(ca_cert.subject)
        .public_key(public_key)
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


def _replace_cert(path: Path, cert: x509.Certificate) -> None:
    # Atomic: a host reading its certificate never sees half a file.
    tmp = path.with_name(path.name + ".new")
    _write_cert(tmp, cert)
    os.replace(tmp, path)


def _refuse_overwrite(files: HostFiles, host: str, force: bool) -> None:
    if not force and (files.key.exists() or files.cert.exists()):
        raise CertError(
            f"{files.key.parent} already holds {host!r}'s key or certificate "
            f"({files.key.name}); replacing it cuts that host off until the new files are "
            f"copied there (pass --force to do it anyway; `certs renew` keeps the key)"
        )


def issue(
    folder: str | os.PathLike,
    host: str,
    *,
    ips: list[str] | tuple[str, ...] = (),
    dns: list[str] | tuple[str, ...] = (),
    days: float = HOST_DAYS,
    not_before: dt.datetime | None = None,
    force: bool = False,
) -> HostFiles:
    """Issue ``folder/HOST.pem`` and ``HOST.key`` from the CA in ``folder``.

    The certificate's common name is ``host``; its alternative names are ``host``, every
    ``dns`` name and every ``ips`` address. It serves both as a server and as a client
    certificate. ``days`` and ``not_before`` exist for tests of expiry. Without ``force``
    an existing key or certificate of ``host`` is refused (the ``certs issue`` command).
    """
    _check_name(host)
    folder = Path(folder)
    files = host_files(folder, host)
    _refuse_overwrite(files, host, force)
    key = ec.generate_private_key(ec.SECP256R1())
    cert = _sign(folder, host, key.public_key(), _sans(host, ips, dns), days, not_before)
    _write_key(files.key, key)
    _write_cert(files.cert, cert)
    return files


def renew(folder: str | os.PathLike, host: str, *, days: float = HOST_DAYS) -> HostFiles:
    """A new certificate for ``host``'s existing key, with the same names, valid ``days``
    from now (``HOST.pem`` replaced atomically; ``HOST.key`` untouched)."""
    folder = Path(folder)
    files = host_files(folder, host)
    old = load_cert(files.cert)
    key = load_key(files.key)
    try:
        sans = list(old.extensions.get_extension_for_class(x509.SubjectAlternativeName).value)
    except x509.ExtensionNotFound:
        sans = _sans(host, (), ())
    _replace_cert(files.cert, _sign(folder, host, key.public_key(), sans, days, None))
    return files


def request(
    folder: str | os.PathLike,
    host: str,
    *,
    ips: list[str] | tuple[str, ...] = (),
    dns: list[str] | tuple[str, ...] = (),
    force: bool = False,
) -> Path:
    """On the host: make ``folder/HOST.key`` (never leaves it) and ``HOST.csr`` (a signing
    request naming the host and its addresses, for ``certs sign`` on the CA's machine)."""
    _check_name(host)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    files = host_files(folder, host)
    _refuse_overwrite(files, host, force)
    key = ec.generate_private_key(ec.SECP256R1())
    csr = (
        x509.CertificateSigningRequestBuilder()
        .subject_name(_name(host))
        .add_extension(x509.SubjectAlternativeName(_sans(host, ips, dns)), critical=False)
        .sign(key, hashes.SHA256())
    )
    _write_key(files.key, key)
    path = folder / f"{host}.csr"
    path.write_bytes(csr.public_bytes(serialization.Encoding.PEM))
    return path


def sign(
    folder: str | os.PathLike, csr_path: str | os.PathLike, *, days: float = HOST_DAYS
) -> Path:
    """On the CA's machine: sign a ``certs request`` file; write ``folder/HOST.pem`` (the
    host's name and addresses are the request's) and return its path."""
    folder, csr_path = Path(folder), Path(csr_path)
    try:
        csr = x509.load_pem_x509_csr(csr_path.read_bytes())
    except FileNotFoundError:
        raise CertError(f"signing request {csr_path} does not exist") from None
    except (OSError, ValueError) as e:
        raise CertError(f"signing request {csr_path} cannot be read: {e}") from None
    if not csr.is_signature_valid:
        raise CertError(f"signing request {csr_path}: its signature does not match its key")
    names = csr.subject.get_attributes_for_oid(NameOID.COMMON_NAME)
    host = str(names[0].value) if names else ""
    _check_name(host)
    try:
        sans = list(csr.extensions.get_extension_for_class(x509.SubjectAlternativeName).value)
    except x509.ExtensionNotFound:
        sans = _sans(host, (), ())
    path = host_files(folder, host).cert
    _replace_cert(path, _sign(folder, host, csr.public_key(), sans, days, None))
    return path


def install(folder: str | os.PathLike, cert: str | os.PathLike, ca: str | os.PathLike) -> Path:
    """On the host: put a signed certificate (and the lab CA's) beside the key that
    ``certs request`` made, after checking they belong together; the certificate's path."""
    folder = Path(folder)
    host = common_name(load_cert(Path(cert)))
    files = host_files(folder, host)
    staged = HostFiles(Path(ca), Path(cert), files.key)
    check_certificate(staged, host)  # the key here, the CA given, valid now
    if Path(ca).resolve() != files.ca.resolve():
        _replace_cert(files.ca, load_cert(Path(ca)))
    if Path(cert).resolve() != files.cert.resolve():
        _replace_cert(files.cert, load_cert(Path(cert)))
    csr = folder / f"{host}.csr"
    if csr.exists():
        csr.unlink()
    return files.cert


# -- revocation by serial ------------------------------------------------------------------
SERIAL_PREFIX = "serial:"


def revoked_serials_of(dep) -> dict[int, str]:
    """The serials a deployment revokes (``[security] revoked = ["serial:HEX"]``, beside
    names), each with the text it was written as; a bad one is refused naming the file."""
    from agents.deployment.deployment import DeploymentError
    from common.zenoh_session import parse_serial

    out: dict[int, str] = {}
    for entry in dep.revoked:
        if entry.lower().startswith(SERIAL_PREFIX):
            try:
                out[parse_serial(entry)] = entry
            except ValueError as e:
                raise DeploymentError(f"{dep.path}: security.revoked: {e}") from None
    return out


def write_revoked(dep) -> Path | None:
    """Write the deployment's revoked serials into its certs folder
    (:data:`common.zenoh_session.REVOKED_SERIALS`), where every session of the host reads
    them when it opens (a router presenting one is refused); None without certificates.
    The file is replaced only when its text changes."""
    from common.zenoh_session import REVOKED_SERIALS

    if dep.certs is None:
        return None
    serials = sorted(revoked_serials_of(dep))
    path = Path(dep.certs) / REVOKED_SERIALS
    text = "# written by terresoro up from [security] revoked; one serial a line\n"
    text += "".join(f"{s:x}\n" for s in serials)
    if not serials and not path.exists():
        return None
    try:
        if path.read_text(encoding="utf-8") == text:
            return path
    except OSError:
        pass
    path.write_text(text, encoding="utf-8")
    return path


def serial_of(cert) -> str:
    """A certificate's serial number as :func:`write_revoked` and ``certs show`` write it."""
    return f"{cert.serial_number:x}"
