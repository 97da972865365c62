"""What ``terresoro up`` checks before it starts anything (``up --print`` too).

A deployment that is wrong in one place used to surface only when that agent started and
exited 2, and ``up`` restarted it for ever. Now every problem is found first and reported
together, one line each:

- every agent of every host: its command line parses as ``terresoro`` parses it (the
  command exists, its options are known and of the right type), and its ``set`` keys (and
  the bus flags ``up`` adds) are keys of the configuration schema with values of the right
  type and range, read against the configuration file the agent will read (its
  ``terresoro.toml`` beside the deployment file, or ``$TERRESORO_CONFIG``);
- with ``[security] certs``: every certificate file this host will use (its own and, on a
  router host, its router's ``HOST-router``): present, readable, issued by the lab CA for
  that name, valid now, its key matching (:func:`common.tls.check_certificate`).
"""

from __future__ import annotations

import contextlib
import io
import os
from pathlib import Path

from agents.deployment.deployment import Deployment, DeploymentError

__all__ = ["check_agents", "check_certificates", "check_host"]


def _parse(argv: list[str]):
    """The parsed ``terresoro ARGV`` namespace, or the parser's own error line."""
    from agents.cli import build_parser

    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err):
            return build_parser().parse_args(argv), ""
    except SystemExit:
        lines = [x for x in err.getvalue().splitlines() if x.strip()]
        return None, lines[-1] if lines else "does not parse"


def _config_file(dep: Deployment) -> str | None:
    """The configuration file the agents read: ``up`` starts them in the deployment
    file's folder, with this environment."""
    from common.config import DEFAULT_FILE, ENV_VAR

    env = os.environ.get(ENV_VAR)
    if env:
        p = Path(env)
        return str(p if p.is_absolute() else dep.path.resolve().parent / p)
    local = dep.path.resolve().parent / DEFAULT_FILE
    return str(local) if local.is_file() else None


def check_agents(dep: Deployment) -> list[str]:
    """One sentence per agent of the file whose command line or ``set`` keys are wrong."""
    from agents.cli.flags import config_from_args
    from common.config import ConfigError, load_config

    problems = []
    config_file = _config_file(dep)
    for host in dep.hosts.values():
        for name, argv in dep.children(host.name):
            where = f"{dep.path}: [hosts.{host.name}.agents.{name}]"
            if name == "router":
                where = f"{dep.path}: [hosts.{host.name}] router"
            sets = [argv[k + 1] for k, a in enumerate(argv[:-1]) if a == "--set"]
            bad = []
            for item in [*sets, None]:  # each key alone, then all together (ranges)
                if item is None and bad:
                    break
                try:
                    load_config(config_file, [item] if item else sets)
                except ConfigError as e:
                    bad.append(f"{where}: set: {e}")
            if bad:
                problems += bad
                continue
            args, err = _parse(argv)
            if args is None:
                problems.append(f"{where}: `terresoro {' '.join(argv[:2])} ...`: {err}")
                continue
            if config_file and not getattr(args, "config", None):
                args.config = config_file
            try:
                config_from_args(args)  # with the flags (--robot-kind, ...) too
            except (ConfigError, ValueError) as e:
                problems.append(f"{where}: {e}")
    return problems


def check_certificates(dep: Deployment, host_name: str) -> list[str]:
    """One sentence per certificate of ``host_name`` (and its router) that Zenoh's
    handshake would refuse (none without ``[security] certs``)."""
    from common.tls import CertError, check_certificate, host_files

    if dep.certs is None:
        return []
    host = dep.host(host_name)
    names = [host.name] + ([dep.router_identity(host)] if host.router else [])
    problems: list[str] = []
    for name in names:
        try:
            check_certificate(host_files(dep.certs, name), name)
        except CertError as e:
            who = "router uses" if name != host.name else "agents use"
            line = f"{e} (host {host_name}'s {who} it)"
            if str(e) not in "".join(problems):  # a missing CA once, not per certificate
                problems.append(line)
    return problems


def check_host(dep: Deployment, host_name: str) -> None:
    """Everything of the module doc for ``up --host host_name``; raises DeploymentError
    listing every problem found."""
    dep.host(host_name)  # an unknown host first: nothing else is worth saying
    certs = check_certificates(dep, host_name)
    problems = check_agents(dep) + certs
    if problems:
        head = f"{dep.path}: {len(problems)} problem(s), nothing started:"
        if certs:
            problems.append(
                f"(certificates are made with `terresoro certs init {dep.certs}`, the lab CA "
                f"once, and `terresoro certs issue {dep.certs} --deployment {dep.path}`)"
            )
        raise DeploymentError("\n  ".join([head, *problems]))
