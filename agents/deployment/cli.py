"""``terresoro up`` (a host of a deployment file, or its systemd units) and ``terresoro certs``."""

from __future__ import annotations

import argparse

from agents.cli.flags import guarded

__all__ = ["register"]


def register(sub: argparse._SubParsersAction, parent: argparse.ArgumentParser) -> None:
    """Add ``terresoro up`` and ``terresoro certs init|issue|show``."""
    p = sub.add_parser(
        "up",
        help="run one host's agents of a deployment file (restarts, logs, clean stop)",
        description="Start the router and agents that DEPLOYMENT gives host NAME, each a "
        "child process with its log in LOG_DIR/NAME/<agent>.log; restart a crashed one "
        "with back-off (reported); stop them all on Ctrl-C or SIGTERM. With --systemd DIR, "
        "write one systemd unit per host instead (`terresoro-<host>.service`).",
        epilog="The file format and a worked example: the README, 'Running agents on "
        "separate machines'.",
    )
    p.add_argument("deployment", help="deployment file (TOML)")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--host", help="the host of the file this machine is")
    g.add_argument("--systemd", metavar="DIR", help="write systemd units for every host")
    p.add_argument("--print", action="store_true", help="print the commands and exit")
    p.add_argument(
        "--prefix",
        default="/opt/terresoro",
        help="with --systemd: where terresoro, its .venv and the deployment file are on the "
        "hosts (/opt/terresoro)",
    )
    p.add_argument(
        "--user",
        default="terresoro",
        help="with --systemd: the system user the units run as (terresoro; never root)",
    )
    p.add_argument(
        "--python",
        default="",
        help="with --systemd: the hosts' interpreter (PREFIX/.venv/bin/python)",
    )
    p.set_defaults(func=guarded(cmd_up))

    _register_certs(sub)


def _register_certs(sub: argparse._SubParsersAction) -> None:
    """``terresoro certs init|issue|show|renew|request|sign|install``."""
    c = sub.add_parser(
        "certs",
        help="lab certificate authority and host certificates for mutual TLS",
        description="Make the lab CA (init) and the hosts' certificates, for the mutual TLS "
        "and access control that a deployment file's [security] certs turns on. Keys that "
        "never leave their host: `request` on the host, `sign` on the CA's machine, "
        "`install` on the host; `issue` makes keys centrally (a trial). The CA key "
        "(DIR/ca.key) signs certificates: keep it on one machine. `renew` re-signs a key, "
        "`show` lists them (revoked, expiring soon).",
    )
    csub = c.add_subparsers(
        dest="certs_command", metavar="{init,issue,show,renew,request,sign,install}"
    )
    i = csub.add_parser("init", help="make the lab CA in DIR (ca.pem, ca.key)")
    i.add_argument("dir")
    i.add_argument("--force", action="store_true", help="replace an existing CA")
    i.set_defaults(func=guarded(cmd_certs_init))
    s = csub.add_parser(
        "issue",
        help="issue host certificates (DIR/HOST.pem, HOST.key)",
        description="Issue a certificate for each HOST, its common name the host's name "
        "and its alternative names the given addresses (a router's must include the address "
        "clients connect to; 127.0.0.1 is always added). With --deployment, issue one for "
        "every host and router of the file, with their addresses.",
    )
    s.add_argument("dir")
    s.add_argument("hosts", nargs="*", metavar="HOST")
    s.add_argument("--deployment", metavar="FILE", help="issue for every host of this file")
    s.add_argument("--ip", action="append", default=[], help="an IP address of the host")
    s.add_argument("--dns", action="append", default=[], help="another DNS name of the host")
    s.add_argument("--days", type=float, default=825, help="validity in days (825)")
    s.add_argument("--force", action="store_true", help="replace an existing key")
    s.set_defaults(func=guarded(cmd_certs_issue))
    w = csub.add_parser(
        "show",
        help="list the certificates in DIR",
        description="List the certificates in DIR; with --deployment, mark the ones its "
        "[security] revoked names and warn about any that expires within 30 days.",
    )
    w.add_argument("dir")
    w.add_argument("--deployment", metavar="FILE", help="mark revoked, warn about expiry")
    w.set_defaults(func=guarded(cmd_certs_show))
    r = csub.add_parser(
        "renew",
        help="a new certificate for HOST's existing key (same names)",
        description="Sign a new certificate for each HOST's key in DIR, with the same names, "
        "valid --days from now; the key does not change (copy only HOST.pem to the host).",
    )
    r.add_argument("dir")
    r.add_argument("hosts", nargs="+", metavar="HOST")
    r.add_argument("--days", type=float, default=825, help="validity in days (825)")
    r.set_defaults(func=guarded(cmd_certs_renew))
    q = csub.add_parser(
        "request",
        help="on a host: its key (stays there) and a signing request DIR/HOST.csr",
        description="Make DIR/HOST.key (it never leaves this host) and DIR/HOST.csr; take the "
        ".csr to the CA's machine (`certs sign`), bring back HOST.pem and ca.pem "
        "(`certs install`).",
    )
    q.add_argument("dir")
    q.add_argument("host", metavar="HOST")
    q.add_argument("--ip", action="append", default=[], help="an IP address of the host")
    q.add_argument("--dns", action="append", default=[], help="another DNS name of the host")
    q.add_argument("--force", action="store_true", help="replace an existing key")
    q.set_defaults(func=guarded(cmd_certs_request))
    g2 = csub.add_parser("sign", help="on the CA's machine: sign HOST.csr into DIR/HOST.pem")
    g2.add_argument("dir", help="the CA's folder (ca.pem, ca.key)")
    g2.add_argument("csr", help="a request made by `certs request`")
    g2.add_argument("--days", type=float, default=825, help="validity in days (825)")
    g2.set_defaults(func=guarded(cmd_certs_sign))
    n = csub.add_parser(
        "install", help="on a host: put HOST.pem and ca.pem beside the key, checked"
    )
    n.add_argument("dir", help="the host's folder (where `certs request` left the key)")
    n.add_argument("cert", help="HOST.pem from `certs sign`")
    n.add_argument("ca", help="the lab CA's ca.pem")
    n.set_defaults(func=guarded(cmd_certs_install))

    def no_sub(_args):
        c.print_help()
        return 2

    c.set_defaults(func=no_sub)


def cmd_up(args: argparse.Namespace) -> int:
    from agents.deployment.deployment import load_deployment

    dep = load_deployment(args.deployment)
    if args.systemd:
        from agents.deployment.up import write_systemd_units

        units = write_systemd_units(
            dep, args.systemd, prefix=args.prefix, user=args.user, python=args.python
        )
        for path in units:
            print(f"wrote {path}")
        print(
            f"the units run {args.prefix}/{dep.path.name} as user {args.user!r}; on each host: "
            f"sudo useradd --system --home-dir {args.prefix} {args.user} (once), copy the "
            f"file and its pki/ there (chown {args.user}), then sudo cp "
            f"{args.systemd}/terresoro-HOST.service /etc/systemd/system/ && sudo systemctl "
            f"enable --now terresoro-HOST"
        )
        return 0
    if args.print:
        for name, argv in dep.children(args.host):
            print(f"{name}: terresoro {' '.join(argv)}")
        return 0
    from agents.deployment.up import HostRunner
    from common.lifecycle import install_stop_handlers

    stop = install_stop_handlers()
    return HostRunner(dep, args.host).run(stop)


def cmd_certs_init(args: argparse.Namespace) -> int:
    from agents.deployment import certs

    path = certs.init_ca(args.dir, force=args.force)
    print(f"made the lab CA: {certs.describe(path)} (key {path.with_suffix('.key')})")
    return 0


def cmd_certs_issue(args: argparse.Namespace) -> int:
    from agents.deployment import certs

    todo: list[tuple[str, list[str], list[str]]] = []
    if args.deployment:
        from agents.deployment.deployment import load_deployment

        dep = load_deployment(args.deployment)
        todo += [(name, [addr], dep.names_of(name)) for name, addr in dep.identities()]
    todo += [(h, list(args.ip), []) for h in args.hosts]
    if not todo:
        raise ValueError("name at least one HOST, or --deployment FILE")
    for host, ips, names in todo:
        ips = list(dict.fromkeys([*ips, "127.0.0.1"]))
        dns = list(dict.fromkeys([*names, *args.dns]))
        files = certs.issue(args.dir, host, ips=ips, dns=dns, days=args.days, force=args.force)
        print(f"issued {certs.describe(files.cert)}")
    return 0


EXPIRY_WARNING_DAYS = 30


def cmd_certs_show(args: argparse.Namespace) -> int:
    import datetime as dt
    import sys
    from pathlib import Path

    from agents.deployment import certs
    from common.tls import common_name, load_cert, utc_now

    revoked: set[str] = set()
    serials: dict[int, str] = {}
    if args.deployment:
        from agents.deployment.deployment import load_deployment

        dep = load_deployment(args.deployment)
        revoked, serials = set(dep.revoked), certs.revoked_serials_of(dep)
    soon = utc_now() + dt.timedelta(days=EXPIRY_WARNING_DAYS)
    for path in sorted(Path(args.dir).glob("*.pem")):
        cert = load_cert(path)
        mark = "  REVOKED (security.revoked)" if common_name(cert) in revoked else ""
        if cert.serial_number in serials:
            mark = f"  REVOKED (security.revoked {serials[cert.serial_number]})"
            if common_name(cert) not in revoked and not _is_router(common_name(cert)):
                # The routers' policy knows names: a client's serial alone lets it in.
                print(
                    f"warning: {path.name} is revoked by serial, but routers refuse clients by "
                    f"name only: add {common_name(cert)!r} to security.revoked too",
                    file=sys.stderr,
                )
        print(certs.describe(path) + f", serial {certs.serial_of(cert)}" + mark)
        if not mark and cert.not_valid_after_utc <= soon:
            left = (cert.not_valid_after_utc - utc_now()).days
            print(
                f"warning: {path.name} expires in {left} days: `terresoro certs renew "
                f"{args.dir} {common_name(cert)}` and copy it to its host",
                file=sys.stderr,
            )
    return 0


def _is_router(name: str) -> bool:
    return name.endswith("-router")


def cmd_certs_renew(args: argparse.Namespace) -> int:
    from agents.deployment import certs

    for host in args.hosts:
        files = certs.renew(args.dir, host, days=args.days)
        print(f"renewed {certs.describe(files.cert)} (same key)")
    return 0


def cmd_certs_request(args: argparse.Namespace) -> int:
    from agents.deployment import certs

    ips = list(dict.fromkeys([*args.ip, "127.0.0.1"]))
    csr = certs.request(args.dir, args.host, ips=ips, dns=args.dns, force=args.force)
    print(
        f"made {csr.with_suffix('.key')} (keep it here) and {csr}: take {csr.name} to the "
        f"CA's machine, `terresoro certs sign PKI {csr.name}`, bring back {args.host}.pem and "
        f"ca.pem, then `terresoro certs install {args.dir} {args.host}.pem ca.pem`"
    )
    return 0


def cmd_certs_sign(args: argparse.Namespace) -> int:
    from agents.deployment import certs

    path = certs.sign(args.dir, args.csr, days=args.days)
    print(f"signed {certs.describe(path)}")
    return 0


def cmd_certs_install(args: argparse.Namespace) -> int:
    from agents.deployment import certs

    path = certs.install(args.dir, args.cert, args.ca)
    print(f"installed {certs.describe(path)}, checked against its key and the lab CA")
    return 0
