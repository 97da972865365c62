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
    p.set_defaults(func=guarded(cmd_up))

    c = sub.add_parser(
        "certs",
        help="lab certificate authority and host certificates for mutual TLS",
        description="Make the lab CA (init) and one certificate per host (issue), for the "
        "mutual TLS and access control that a deployment file's [security] certs turns on. "
        "The CA key (DIR/ca.key) signs certificates: keep it on one machine; copy ca.pem, "
        "HOST.pem and HOST.key to each host.",
    )
    csub = c.add_subparsers(dest="certs_command", metavar="{init,issue,show}")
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
    s.set_defaults(func=guarded(cmd_certs_issue))
    w = csub.add_parser("show", help="list the certificates in DIR")
    w.add_argument("dir")
    w.set_defaults(func=guarded(cmd_certs_show))

    def no_sub(_args):
        c.print_help()
        return 2

    c.set_defaults(func=no_sub)


def cmd_up(args: argparse.Namespace) -> int:
    from agents.deployment.deployment import load_deployment

    dep = load_deployment(args.deployment)
    if args.systemd:
        from agents.deployment.up import write_systemd_units

        for path in write_systemd_units(dep, args.systemd):
            print(f"wrote {path}")
        print(
            f"install: sudo cp {args.systemd}/terresoro-HOST.service /etc/systemd/system/ && "
            f"sudo systemctl enable --now terresoro-HOST (on each host, its own unit)"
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

    todo: list[tuple[str, list[str]]] = []
    if args.deployment:
        from agents.deployment.deployment import load_deployment

        dep = load_deployment(args.deployment)
        todo += [(name, [addr]) for name, addr in dep.identities()]
    todo += [(h, list(args.ip)) for h in args.hosts]
    if not todo:
        raise ValueError("name at least one HOST, or --deployment FILE")
    for host, ips in todo:
        ips = list(dict.fromkeys([*ips, "127.0.0.1"]))
        files = certs.issue(args.dir, host, ips=ips, dns=args.dns, days=args.days)
        print(f"issued {certs.describe(files.cert)}")
    return 0


def cmd_certs_show(args: argparse.Namespace) -> int:
    from pathlib import Path

    from agents.deployment import certs

    for path in sorted(Path(args.dir).glob("*.pem")):
        print(certs.describe(path))
    return 0
