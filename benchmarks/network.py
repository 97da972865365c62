"""Pose latency from frame capture to the planner's host: loopback, across veth hosts, with TLS.

    sudo python benchmarks/network.py [--seconds 20] [--faults]

Runs the simulator (overhead camera) and the camera agent on a "vision" host, a router on
its own host and a listener on the "desktop" host (where the planner would run), three ways
in the same run: (a) everything on one host's loopback, (b) hosts as network namespaces
joined by veth pairs to a bridge (tests/netlab.py), plain TCP, (c) the same with mutual TLS
(`terresoro certs`). The latency is the listener's receive time minus the pose's stamp (its
frame's capture time): rendering excluded, localization, two bus hops and decoding
included. Prints p50 and p99 of each and the ratios veth/loopback and TLS/TCP. With
--faults it then runs tests/test_faults.py (about 2 minutes) and prints its table: per fault,
the time to the robot at rest, from recovery to moving again, and the longest silence the
healthy hosts saw. Needs root (network namespaces).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from netlab import NetLab, unavailable  # noqa: E402

PROBE = [sys.executable, str(ROOT / "tests/netlab_probe.py")]


def _sim_and_camera(lab: NetLab, host: str, flags: list[str]) -> None:
    lab.terresoro(host, "sim", "sim", "--world", "world1", "--speed", "1", "--wait", *flags)
    lab.terresoro(host, "camera", "camera", "--source", "bus", "--wait", *flags)


def _latencies(probe, seconds: float) -> list[float]:
    deadline = time.monotonic() + 60
    while not any(line.startswith("S pose") for _, line in list(probe.lines)):
        if time.monotonic() > deadline:
            raise RuntimeError("no pose arrived in 60 s:\n" + probe.text()[-2000:])
        time.sleep(0.1)
    t0 = time.time() + 2.0  # let the first frames through the caches
    time.sleep(2.0 + seconds)
    out = []
    for _, line in list(probe.lines):
        parts = line.split()
        if parts[:2] == ["S", "pose"] and float(parts[2]) >= t0 and float(parts[3]) > 0:
            out.append((float(parts[2]) - float(parts[3])) * 1000)
    return sorted(out)


def _p(v: list[float], q: float) -> float:
    return v[min(len(v) - 1, int(round(q / 100 * (len(v) - 1))))] if v else float("nan")


def loopback(seconds: float) -> list[float]:
    with NetLab(["one"]) as lab:
        ep = "tcp/127.0.0.1:7447"
        lab.terresoro("one", "router", "router", "--listen", ep)
        _sim_and_camera(lab, "one", ["--connect", ep])
        probe = lab.start("one", "probe", [*PROBE, ep, "pose"])
        return _latencies(probe, seconds)


def across(seconds: float, pki: Path | None) -> list[float]:
    with NetLab(["router", "vision", "desktop"]) as lab:
        scheme = "tls" if pki else "tcp"
        ep = f"{scheme}/{lab.addr['router']}:7447"
        sec = ["--set", f"bus.certs={pki}"] if pki else []
        if pki:
            from common import certs

            certs.issue(pki, "router", ips=[lab.addr["router"]])
            for h in ("vision", "desktop"):
                certs.issue(pki, h, ips=[lab.addr[h]])
        lab.terresoro(
            "router", "router", "router", "--listen", ep, *sec, "--set", "bus.host=router"
        )
        _sim_and_camera(lab, "vision", ["--connect", ep, *sec, "--set", "bus.host=vision"])
        if pki:
            # The listener is plain zenoh; give it the desktop's certificate through a file.
            import json

            from common.bus import BusConfig, tls_settings

            conf = tempfile.NamedTemporaryFile("w", suffix=".json5", delete=False)
            tls = tls_settings(BusConfig(certs=str(pki), host="desktop"))
            json.dump({"transport": {"link": {"tls": tls}}}, conf)
            conf.close()
            env = {"TERRESORO_PROBE_CONFIG": conf.name}
        else:
            env = {}
        probe = lab.start("desktop", "probe", [*PROBE, ep, "pose"], env=env)
        return _latencies(probe, seconds)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="poses measured per case (20)")
    ap.add_argument("--faults", action="store_true", help="also the fault-to-stop times")
    args = ap.parse_args()
    why = unavailable()
    if why:
        print(f"network benchmark skipped: {why}")
        return 0
    load = os.getloadavg()
    cases = {"loopback (one host)": loopback(args.seconds)}
    cases["veth hosts, TCP"] = across(args.seconds, None)
    with tempfile.TemporaryDirectory() as d:
        from common import certs

        certs.init_ca(d)
        cases["veth hosts, mutual TLS"] = across(args.seconds, Path(d))
    print(
        f"pose capture -> desktop host, {args.seconds:g} s a case; load {load[0]:.2f} "
        f"{load[1]:.2f} {load[2]:.2f} (2 cores shared: figures are noisy, ratios less so)"
    )
    for name, v in cases.items():
        print(f"  {name:<24} p50 {_p(v, 50):6.2f} ms  p99 {_p(v, 99):6.2f} ms  ({len(v)} poses)")
    lo, tcp, tls = cases.values()
    print(
        f"  veth/loopback p50 x{_p(tcp, 50) / _p(lo, 50):.2f}, p99 x{_p(tcp, 99) / _p(lo, 99):.2f};"
        f"  TLS/TCP p50 x{_p(tls, 50) / _p(tcp, 50):.2f}, p99 x{_p(tls, 99) / _p(tcp, 99):.2f}"
    )
    if args.faults:
        import subprocess

        r = subprocess.run(
            [sys.executable, "-m", "pytest", "-q", "-s", "-p", "no:cacheprovider",
             "tests/test_faults.py"],
            cwd=ROOT, capture_output=True, text=True,
        )  # fmt: skip
        keep = ("run:", "fault ", "robot ", "vision ", "logger ", "planner ", "router ", "latency")
        print(*[x for x in r.stdout.splitlines() if x.startswith(keep)], sep="\n")
        if r.returncode:
            print(r.stdout[-3000:])
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
