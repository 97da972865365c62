"""Pose latency from frame capture to the planner's host: loopback, across veth hosts, with TLS.

    sudo python benchmarks/network.py [--seconds 20] [--faults]

Runs the simulator (overhead camera) and the camera agent on a "vision" host, a router on
its own host and a listener on the "desktop" host (where the planner would run), three ways
in the same run: (a) everything on one host's loopback, (b) hosts as network namespaces
joined by veth pairs to a bridge (tests/support/netlab.py), plain TCP, (c) the same with mutual TLS
(`terresoro certs`). The latency is the listener's receive time minus the pose's stamp (its
frame's capture time): rendering excluded, localization, two bus hops and decoding
included. Prints p50 and p99 of each and the ratios veth/loopback and TLS/TCP.

With --faults it runs tests/system/test_faults.py instead, twice (about 4 minutes): with the
project's Zenoh settings (common/bus.py: runtime workers, 100 ms wait_before_close, connect
retry every 0.25-1 s) and with Zenoh's stock ones (TERRESORO_ZENOH_STOCK=1, the baseline),
and prints each run's table (per fault: the time to the robot at rest, from recovery to
moving again, the longest silences healthy hosts heard) and, per fault, the worst silence of
the two runs side by side. Needs root (network namespaces).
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

from support.netlab import NetLab, unavailable  # noqa: E402

PROBE = [sys.executable, str(ROOT / "tests/support/netlab_probe.py")]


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
            from agents.deployment import certs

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

            from common.zenoh_session import BusConfig, tls_settings

            conf = tempfile.NamedTemporaryFile("w", suffix=".json5", delete=False)
            tls = tls_settings(BusConfig(certs=str(pki), host="desktop"))
            json.dump({"transport": {"link": {"tls": tls}}}, conf)
            conf.close()
            env = {"TERRESORO_PROBE_CONFIG": conf.name}
        else:
            env = {}
        probe = lab.start("desktop", "probe", [*PROBE, ep, "pose"], env=env)
        return _latencies(probe, seconds)


def _fault_run(stock: bool) -> tuple[list[str], dict[str, float], int]:
    """One run of tests/system/test_faults.py: its printed lines, the worst silence a healthy host
    heard per fault (from the faults.json the test writes), and pytest's exit code.
    ``stock``: Zenoh's own runtime, wait_before_close and connect retry
    (TERRESORO_ZENOH_STOCK=1) instead of the project's."""
    import json
    import subprocess

    env = dict(os.environ, TERRESORO_ZENOH_STOCK="1" if stock else "0")
    with tempfile.TemporaryDirectory() as base:
        r = subprocess.run(
            [sys.executable, "-m", "pytest", "-q", "-s", "-p", "no:cacheprovider",
             "--basetemp", base, "tests/system/test_faults.py", "-k", "closed_loop"],
            cwd=ROOT, capture_output=True, text=True, env=env,
        )  # fmt: skip
        found = list(Path(base).glob("*/faults.json"))
        faults = json.loads(found[0].read_text()) if found else []
    keep = ("run:", "fault ", "robot ", "vision ", "logger ", "planner ", "router ", "latency")
    lines = [x for x in r.stdout.splitlines() if x.startswith(keep)]
    worst = {f["name"]: max(f["silence"].values()) for f in faults if f["silence"]}
    if r.returncode and not worst:
        print(r.stdout[-3000:], r.stderr[-2000:])
    return lines, worst, r.returncode


def faults() -> int:
    """The fault run twice, the project's Zenoh settings and Zenoh's stock ones."""
    runs = {}
    for label, stock in (("project settings", False), ("Zenoh stock (baseline)", True)):
        print(f"\n== tests/system/test_faults.py, {label} (about 2 minutes)", flush=True)
        lines, worst, code = _fault_run(stock)
        print(*lines, sep="\n")
        print(f"(pytest exit code {code})")
        runs[label] = worst
    ours, stock = runs.values()
    print("\nworst silence a healthy host heard, per fault: project / stock")
    for name in ours:
        a, b = ours[name], stock.get(name, float("nan"))
        print(f"  {name:<34} {a:5.2f} s / {b:5.2f} s  (x{a / b:.2f} of the baseline)")
    return 0 if ours and max(ours.values()) < 1.0 else 1


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="poses measured per case (20)")
    ap.add_argument(
        "--faults", action="store_true", help="the fault run instead, ours beside Zenoh's stock"
    )
    args = ap.parse_args()
    why = unavailable()
    if why:
        print(f"network benchmark skipped: {why}")
        return 0
    if args.faults:
        return faults()
    load = os.getloadavg()
    cases = {"loopback (one host)": loopback(args.seconds)}
    cases["veth hosts, TCP"] = across(args.seconds, None)
    with tempfile.TemporaryDirectory() as d:
        from agents.deployment import certs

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
    return 0


if __name__ == "__main__":
    sys.exit(main())
