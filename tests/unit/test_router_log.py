"""The router's log: Zenoh's access-control trace lines become one line per denial
(agents/cli/router_log.py); the lines are those Zenoh 1.10 prints, as captured here."""

from __future__ import annotations

from agents.cli.router_log import DenialLog

T = "2026-12-19T23:23:05.494847Z TRACE rx-3 ThreadId(13) "
A = "zenoh::net::routing::interceptor::access_control: "
ZID = "5fa4b017903e40e3b75257d0304bcb"
CACHING = [
    f"{T}{A}ACL (ingress): caching permissions for `terresoro/r1/goal` ...",
    f"{T}{A}{ZID} on Interface(lo)+CertCommonName(logger)+Transport(Tls)+{ZID} is unauthorized "
    "to Put (ingress) on terresoro/r1/goal",
    f"{T}{A}{ZID} on Interface(lo)+CertCommonName(logger)+Transport(Tls)+{ZID} is authorized "
    "to Declare/Undeclare Subscriber (ingress) on terresoro/r1/goal",
]
DENIED = f"{T}{A}Using cached result: {ZID} is unauthorized to Put (ingress) on terresoro/r1/goal"
ALLOWED = f"{T}{A}Using cached result: {ZID} is authorized to Put (egress) on terresoro/r1/pose"


class Clock:
    t = 0.0

    def __call__(self):
        return self.t


def test_a_denied_message_is_one_line_naming_the_certificate_action_and_key():
    out, clock = [], Clock()
    log = DenialLog(out.append, every=10.0, clock=clock)
    for line in ["terresoro router: listening on tls/127.0.0.1:7447", *CACHING, ALLOWED]:
        log.feed(line)
    # What caching computes for every action, and allowed messages, are not printed.
    assert out == ["terresoro router: listening on tls/127.0.0.1:7447"]
    log.feed(DENIED)
    assert out[1] == (
        "terresoro router: access control denied logger: Put (ingress) on terresoro/r1/goal "
        "(session 5fa4b017)"
    )
    # The same denial again: held back within the window, then counted.
    for _ in range(30):
        clock.t += 0.1
        log.feed(DENIED)
    assert len(out) == 2
    clock.t += 10.0
    log.feed(DENIED)
    assert len(out) == 3 and out[2].endswith("; 30 more since the last such line")


def test_errors_of_the_access_control_itself_are_kept():
    out = []
    log = DenialLog(out.append)
    bad = f"2026-12-19T23:23:05Z ERROR main {A}Access control inizialization error: bad rule"
    log.feed(bad)
    assert out == [bad]
