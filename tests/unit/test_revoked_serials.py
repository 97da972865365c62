"""Revocation by serial (issue 23): the deployment file's ``serial:HEX`` entries, the certs
folder's revoked-serials file that sessions read, and ``certs show`` marking them."""

from __future__ import annotations

import pytest

from agents.deployment import certs
from agents.deployment.cli import cmd_certs_show
from agents.deployment.deployment import DeploymentError, load_deployment
from agents.deployment.policy import access_control
from common.zenoh_session import REVOKED_SERIALS, BusError, parse_serial, revoked_serials

FILE = """
[security]
certs = "pki"
revoked = ["retired", {serials}]
[hosts.desk]
router = true
[hosts.desk.agents.record]
[hosts.laptop]
"""


def test_serials_are_read_as_openssl_and_the_deployment_write_them():
    assert parse_serial("serial:1F2E") == 0x1F2E == parse_serial("1f:2e") == parse_serial("0x1f2e")
    for bad in ("", "serial:", "xyz", "12 34"):
        with pytest.raises(ValueError, match="not a serial number"):
            parse_serial(bad)


def test_the_folder_file_of_revoked_serials_and_its_errors(tmp_path):
    assert revoked_serials(tmp_path) == set()
    (tmp_path / REVOKED_SERIALS).write_text("# a comment\n1f2e\n\nab:cd  # the vision router\n")
    assert revoked_serials(tmp_path) == {0x1F2E, 0xABCD}
    (tmp_path / REVOKED_SERIALS).write_text("1f2e\nnot-hex\n")
    with pytest.raises(BusError, match=f"{REVOKED_SERIALS}, line 2: 'not-hex' is not a serial"):
        revoked_serials(tmp_path)


def _deployment(tmp_path, serials: str):
    pki = tmp_path / "pki"
    if not pki.exists():
        certs.init_ca(pki)
        for name in ("desk", "desk-router", "laptop"):
            certs.issue(pki, name, ips=["127.0.0.1"])
    path = tmp_path / "d.toml"
    path.write_text(FILE.format(serials=serials))
    return load_deployment(path), pki


def test_up_writes_the_serials_where_sessions_read_them_and_a_bad_one_is_refused(tmp_path):
    dep, pki = _deployment(tmp_path, '"serial:00ff"')
    laptop = certs.load_cert(pki / "laptop.pem").serial_number
    dep, pki = _deployment(tmp_path, f'"serial:00ff", "serial:{laptop:x}"')
    path = certs.write_revoked(dep)
    assert path == pki / REVOKED_SERIALS and revoked_serials(pki) == {0xFF, laptop}
    # The names' policy is unchanged by serials: they name no certificate.
    acl = access_control(dep)
    (every,) = [s for s in acl["subjects"] if s["id"] == "any_host"]
    assert "laptop" in every["cert_common_names"] and "retired" not in every["cert_common_names"]
    bad, _ = _deployment(tmp_path, '"serial:zz"')
    with pytest.raises(DeploymentError, match=r"d.toml: security.revoked: 'serial:zz' is not"):
        access_control(bad)
    with pytest.raises(DeploymentError, match="security.revoked"):
        certs.write_revoked(bad)


def test_certs_show_marks_revoked_serials_and_warns_that_clients_need_the_name(tmp_path, capsys):
    import argparse

    dep, pki = _deployment(tmp_path, '"serial:1"')
    router = certs.load_cert(pki / "desk-router.pem").serial_number
    laptop = certs.load_cert(pki / "laptop.pem").serial_number
    dep, pki = _deployment(tmp_path, f'"serial:{router:x}", "serial:{laptop:x}"')
    cmd_certs_show(argparse.Namespace(dir=str(pki), deployment=str(dep.path)))
    out, err = capsys.readouterr()
    lines = {line.split(":")[0].rsplit("/", 1)[-1]: line for line in out.splitlines()}
    assert (
        f"serial {router:x}  REVOKED (security.revoked serial:{router:x})"
        in lines["desk-router.pem"]
    )
    assert "REVOKED" in lines["laptop.pem"] and "REVOKED" not in lines["desk.pem"]
    assert f"serial {certs.serial_of(certs.load_cert(pki / 'desk.pem'))}" in lines["desk.pem"]
    assert "laptop.pem is revoked by serial, but routers refuse clients by name only" in err
    assert "desk-router.pem is revoked" not in err
