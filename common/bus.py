"""The terresoro bus: typed publishers and subscribers, liveliness, queries.

The session comes from :mod:`common.zenoh_session` (configuration, TLS, never Zenoh's
defaults); :class:`BusConfig` and :class:`BusError` are re-exported here, being part of
:class:`Bus`'s own interface.

Subscriber callbacks never run on Zenoh's thread: Zenoh puts each sample into a bounded
ring channel (in Rust, without taking Python's GIL) and the subscription's own worker thread
decodes it and hands it on, so a slow consumer costs queue slots (oldest dropped, counted
from seq gaps), never a stalled network. Frames and poses keep only the
newest; control topics keep up to ``queue`` samples. Control topics are published reliable
with congestion control BLOCK; frames may DROP.

Events are published on the key of their sender, ``events/<agent>`` (the bus's
:attr:`Bus.source`; :mod:`common.keys`), and every subscription to ``events`` reads
``events/**``, taking each event's ``source`` from its key.
"""

from __future__ import annotations

import collections
import logging
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import msgpack
import zenoh

from common import keys as keys_mod
from common.codec import decode_for_key, type_for_key, type_for_topic
from common.keys import Keys
from common.messages import Message, MessageError
from common.realtime import prefer_this_thread, prefer_threads
from common.zenoh_session import BusConfig, BusError, open_session

log = logging.getLogger("terresoro.bus")

__all__ = [
    "BusConfig",
    "BusError",
    "Bus",
    "TypedPublisher",
    "Subscription",
]

_VERSION = "0.1.0"
# Zenoh's threads on a sample's way into a subscriber's ring: rx-N read the links, app-N
# work for the session too (per-thread CPU time while poses flow: both busy)
ZENOH_RECEIVERS = ("rx-", "app-")


class TypedPublisher:
    """Publishes messages of one type on one key, numbering them (``seq``) and stamping
    them when the producer did not."""

    def __init__(
        self, session: zenoh.Session, key: str, droppable: bool, low_priority: bool | None = None
    ):
        self.key = key
        low = droppable if low_priority is None else low_priority
        cc = zenoh.CongestionControl.DROP if droppable else zenoh.CongestionControl.BLOCK
        self._pub = session.declare_publisher(
            key,
            congestion_control=cc,
            reliability=zenoh.Reliability.BEST_EFFORT if droppable else zenoh.Reliability.RELIABLE,
            # Frames queue behind control (a queue of their own, served after it): a slow
            # link full of frames delays no pose, command or estop.
            priority=zenoh.Priority.DATA_LOW if low else zenoh.Priority.DATA,
        )
        self._seq = 0
        self._lock = threading.Lock()
        self.published = 0

    def put(self, msg: Message) -> Message:
        """Publish ``msg`` (seq and stamp filled when unset) and return it.

        Thread-safe; numbering and sending happen under one lock, so messages published from
        several threads leave in the order of their seq numbers.
        """
        if not msg.stamp:
            msg.stamp = time.time()
        with self._lock:
            if msg.seq < 0:
                msg.seq = self._seq
            self._seq = msg.seq + 1
            self._pub.put(msg.encode())
            self.published += 1
        return msg

    def put_bytes(self, payload: bytes) -> None:
        """Publish an already encoded payload as it is (replay, tests of bad input)."""
        self._pub.put(payload)
        self.published += 1

    @property
    def matching(self) -> bool:
        """Whether any subscriber matches this publisher's key right now."""
        return bool(self._pub.matching_status.matching)

    def close(self) -> None:
        try:
            self._pub.undeclare()
        except Exception:  # already closed with its session
            pass


@dataclass
class Received:
    """One sample as handed to a raw subscriber: key, payload bytes, receive time."""

    key: str
    payload: bytes
    received: float


class Subscription:
    """A subscriber with a bounded queue and its own worker thread.

    Zenoh's thread only pushes each sample into a Rust ring channel of ``queue`` slots (it
    never takes the GIL, never blocks; when full the oldest sample is dropped, so a queue of
    1 keeps the newest). The worker thread takes samples out, decodes them and runs
    ``callback(item)``, where ``item`` is a decoded message (typed subscriptions), a
    ``(key, message_or_map)`` pair (``any`` subscriptions) or a :class:`Received` (raw).
    Without a callback, take items with :meth:`get`.

    Counters: ``received``, ``malformed`` (rejected payloads; ``last_error`` says why),
    ``dropped`` (messages known lost: gaps in the ``seq`` numbers of a publisher — one key
    and ``source`` — caused by ring overflow or the network, and overflow of the :meth:`get`
    queue; raw subscriptions decode nothing, so their ring overflow is not counted and the
    consumer must check seq itself, as the recorder does), ``callback_errors``.

    :meth:`close` delivers what the ring still holds before undeclaring (Zenoh deletes a
    ring's samples on undeclare): a burst published just before an agent stops is handled,
    not lost. ``realtime``: the worker thread, and Zenoh's receive threads that fill the
    ring, run under a real-time policy where the OS allows it (:mod:`common.realtime`; the
    control path's pose subscription, asked for through :class:`common.agent_shell.AgentShell`).
    """

    #: How long :meth:`close` lets the worker empty the ring (a bus that never goes quiet
    #: must not hold an agent's stop).
    CLOSE_DRAIN_S = 2.0

    def __init__(
        self,
        session: zenoh.Session,
        keyexpr: str,
        *,
        kind: str,
        callback: Callable[[Any], None] | None,
        queue: int,
        on_error: Callable[[MessageError], None] | None = None,
        expected: type[Message] | None = None,
        realtime: bool = False,
    ):
        self.keyexpr = keyexpr
        self._kind = kind  # "typed" | "any" | "raw"
        self._expected = expected
        self._callback = callback
        self._on_error = on_error
        self._out: collections.deque[Any] = collections.deque(maxlen=max(1, queue))
        self._cond = threading.Condition()
        self._closed = False
        self._last_seq: dict[str, int] = {}
        self.received = 0
        self.malformed = 0
        self.dropped = 0
        self.callback_errors = 0
        self.last_error: str = ""
        self.realtime = realtime
        #: What the worker thread obtained (``realtime``): the policy, or why not.
        self.thread_policy = ""
        self._said = ""
        self._closing = threading.Event()
        self._idle = threading.Event()
        self._sub = session.declare_subscriber(keyexpr, zenoh.handlers.RingChannel(max(1, queue)))
        self._handler = self._sub.handler
        self._worker = threading.Thread(target=self._run, name=f"sub:{keyexpr}", daemon=True)
        self._worker.start()

    def _decode(self, item: Received) -> Any:
        """Raw and ``any`` subscriptions (typed ones decode in :meth:`_run`)."""
        if self._kind == "raw":
            return item
        msg = decode_for_key(item.key, item.payload)
        seq = msg.seq if isinstance(msg, Message) else -1
        if seq >= 0:
            self._count_gap((item.key, getattr(msg, "source", "")), seq)
        return item.key, msg

    def _count_gap(self, publisher: tuple[str, str], seq: int) -> None:
        """Count seq numbers skipped by one publisher (key + source) as dropped.

        A late arrival (seq a little below the newest) fills a gap counted before; a seq far
        below means the publisher restarted and numbers again from 0.
        """
        last = self._last_seq.get(publisher)
        if last is None or seq < last - 1000:
            self._last_seq[publisher] = seq
        elif seq > last:
            self.dropped += seq - last - 1
            self._last_seq[publisher] = seq
        elif seq < last and self.dropped > 0:
            self.dropped -= 1

    def _run(self) -> None:
        typed = self._kind == "typed"
        keyexpr = self.keyexpr
        wild = "*" in keyexpr  # events/**: the sample's own key names its sender
        decode = self._expected.decode if typed else None
        recv, try_recv = self._handler.recv, self._handler.try_recv
        quiet_since = None if not self.realtime else 0.0  # monotonic time of the last sample
        while True:
            try:
                sample = try_recv()
                if sample is None:
                    self._idle.set()
                    if self._closing.is_set():
                        break  # close(): the ring is empty, everything was delivered
                    # Blocks in Rust; close() wakes it by undeclaring (the ring is empty).
                    sample = recv()
                    self._idle.clear()
            except Exception:  # the channel closed: subscription undeclared
                break
            if quiet_since is not None:
                quiet_since = self._keep_realtime(quiet_since)
            self.received += 1
            try:
                if typed:
                    # Without wildcards the key is the sample's key: no per-sample key
                    # string (a conversion from Rust), no Received record, no receive time.
                    key = str(sample.key_expr) if wild else keyexpr
                    value = decode(sample.payload.to_bytes(), key=key)
                    if value.seq >= 0:
                        self._count_gap((key, getattr(value, "source", "")), value.seq)
                else:
                    key = str(sample.key_expr)
                    value = self._decode(Received(key, sample.payload.to_bytes(), time.time()))
            except MessageError as e:
                self.malformed += 1
                self.last_error = str(e)
                if self._on_error is not None:
                    try:
                        self._on_error(e)
                    except Exception:
                        log.exception("error handler of %s failed", self.keyexpr)
                elif self.malformed <= 5 or self.malformed % 100 == 0:
                    log.warning("dropped malformed message (%d so far): %s", self.malformed, e)
                continue
            if self._callback is not None:
                try:
                    self._callback(value)
                except Exception:
                    self.callback_errors += 1
                    log.exception("callback of subscription %s failed", self.keyexpr)
            else:
                with self._cond:
                    if len(self._out) == self._out.maxlen:
                        self.dropped += 1
                    self._out.append(value)
                    self._cond.notify_all()
        with self._cond:
            self._closed = True
            self._cond.notify_all()

    def get(self, timeout: float | None = None) -> Any | None:
        """The next item (subscriptions without a callback), or None after ``timeout`` s."""
        deadline = None if timeout is None else time.monotonic() + timeout
        with self._cond:
            while not self._out:
                if self._closed:
                    return None
                remaining = None if deadline is None else deadline - time.monotonic()
                if remaining is not None and remaining <= 0:
                    return None
                self._cond.wait(remaining)
            return self._out.popleft()

    def drain(self) -> list[Any]:
        """All items waiting now (subscriptions without a callback)."""
        with self._cond:
            items = list(self._out)
            self._out.clear()
            return items

    def _keep_realtime(self, last: float) -> float:
        """The real-time policy for this worker and Zenoh's receive threads, on the first
        sample after a silence of a second or more: the rx threads exist once a link does,
        and a reconnected link brings new ones. Returns the time of this sample."""
        now = time.monotonic()
        if now - last >= 1.0:
            got = prefer_this_thread(True)
            self.thread_policy = got.describe()
            if got.realtime:
                rx = prefer_threads(ZENOH_RECEIVERS)
                self.thread_policy += f"; Zenoh's {', '.join(rx) or 'no rx threads'} too"
            if self.thread_policy != self._said:
                self._said = self.thread_policy
                log.info("subscription %s: %s", self.keyexpr, self.thread_policy)
        return now

    def close(self, timeout: float | None = None) -> None:
        """Deliver what the ring holds, then undeclare; the worker stops.

        Zenoh deletes the ring's samples on undeclare, so the worker empties it first (at
        most ``timeout`` s, default :attr:`CLOSE_DRAIN_S`). Called from the worker itself (a
        callback that closes its own subscription), it undeclares at once."""
        self._closing.set()
        me = threading.current_thread() is self._worker
        if not me:
            # A busy worker stops by itself when it next finds the ring empty; an idle one
            # is blocked in recv() on an empty ring (idle set), which undeclaring wakes.
            deadline = time.monotonic() + (self.CLOSE_DRAIN_S if timeout is None else timeout)
            while self._worker.is_alive() and not self._idle.wait(0.01):
                if time.monotonic() >= deadline:
                    break
        try:
            self._sub.undeclare()
        except Exception:
            pass
        if not me:
            self._worker.join(timeout=2.0)

    def stats(self) -> dict[str, Any]:
        return {
            "keyexpr": self.keyexpr,
            "received": self.received,
            "malformed": self.malformed,
            "dropped": self.dropped,
            "callback_errors": self.callback_errors,
            "last_error": self.last_error,
            **({"thread": self.thread_policy} if self.realtime else {}),
        }


class Bus:
    """One agent's connection to the bus: a Zenoh session plus the robot's keys.

    >>> bus = Bus(BusConfig(connect=["tcp/127.0.0.1:7447"]), agent="myscript")  # doctest: +SKIP
    >>> bus.publisher("pose").put(Pose(x=0.1, y=0.2, theta=0.0))                  # doctest: +SKIP
    """

    def __init__(self, cfg: BusConfig | None = None, *, agent: str | None = None):
        """Open the session. With ``agent``, its liveliness token is declared at once; an
        agent that wants "alive" to mean "ready" passes no name and calls
        :meth:`declare_alive` after its subscriptions (the project's agents do)."""
        self.cfg = cfg or BusConfig()
        self.keys = Keys(self.cfg.robot)
        self.session = open_session(self.cfg)
        self.agent = agent
        #: Who this bus speaks for: its events go on ``events/<source>``. The agent shell
        #: sets its agent's name before its publishers; a secure bus (``certs``) of no agent
        #: (a script, ``terresoro pub``) speaks as its host; else None, the plain ``events``.
        self.source: str | None = agent or (self.cfg.host_name if self.cfg.certs else None)
        #: Topics whose subscriptions run real time (:class:`Subscription`'s ``realtime``):
        #: the agent shell sets its agent's control path here before :meth:`subscribe`.
        self.realtime_topics: frozenset[str] = frozenset()
        self._closeables: list[Any] = []
        self._publishers: dict[str, TypedPublisher] = {}
        self._lock = threading.Lock()
        if agent:
            self.declare_alive(agent)

    # -- publish ---------------------------------------------------------------------------
    def publisher(self, topic: str, *, droppable: bool | None = None) -> TypedPublisher:
        """Publisher for ``topic`` of this robot (e.g. ``"pose"``), one per topic; ``events``
        publishes on ``events/<source>`` when the bus has a :attr:`source`."""
        with self._lock:
            pub = self._publishers.get(topic)
            if pub is None:
                cls = type_for_topic(topic)
                low = None  # an explicit ``droppable`` also sets the priority, as before
                if droppable is None:
                    droppable = cls is not None and cls.SPEC.droppable
                    low = None if cls is None else cls.SPEC.low_priority
                key = self.keys.topic(topic)
                if topic == keys_mod.EVENTS and self.source:
                    key = self.keys.events_of(self.source)
                pub = TypedPublisher(self.session, key, droppable, low)
                self._publishers[topic] = pub
                self._closeables.append(pub)
            return pub

    def publish(self, msg: Message) -> Message:
        """Publish ``msg`` on its type's topic for this robot."""
        return self.publisher(msg.TOPIC).put(msg)

    # -- subscribe -------------------------------------------------------------------------
    def subscribe(
        self,
        topic: str,
        callback: Callable[[Message], None] | None = None,
        *,
        queue: int | None = None,
        on_error: Callable[[MessageError], None] | None = None,
        realtime: bool | None = None,
    ) -> Subscription:
        """Subscribe to ``topic`` of this robot, decoding into its message type.

        ``queue`` defaults to 1 (keep newest) for frames, poses and truth, 10000 otherwise.
        ``events`` reads every agent's (``events/**``). ``realtime`` (default: whether
        ``topic`` is one of :attr:`realtime_topics`): the subscription's worker and Zenoh's
        receive threads under a real-time policy where the OS allows it.
        """
        key = keys_mod.widen_events(self.keys.topic(topic))
        cls = type_for_key(key)
        if cls is None:
            raise BusError(f"topic {topic!r} has no message type; use subscribe_any")
        if queue is None:
            queue = 1 if cls.SPEC.keep_newest else 10000
        sub = Subscription(
            self.session,
            key,
            kind="typed",
            callback=callback,
            queue=queue,
            on_error=on_error,
            expected=cls,
            realtime=topic in self.realtime_topics if realtime is None else realtime,
        )
        self._closeables.append(sub)
        return sub

    def subscribe_any(
        self,
        keyexpr: str,
        callback: Callable[[tuple[str, Any]], None] | None = None,
        *,
        queue: int = 10000,
        on_error: Callable[[MessageError], None] | None = None,
    ) -> Subscription:
        """Subscribe to any key expression; items are ``(key, message or plain map)``.
        A key of ``events`` reads every agent's (``events/**``)."""
        sub = Subscription(
            self.session,
            keys_mod.widen_events(keyexpr),
            kind="any",
            callback=callback,
            queue=queue,
            on_error=on_error,
        )
        self._closeables.append(sub)
        return sub

    def subscribe_raw(
        self,
        keyexpr: str,
        callback: Callable[[Received], None] | None = None,
        *,
        queue: int = 100000,
    ) -> Subscription:
        """Subscribe without decoding; items are :class:`Received` (key, bytes, time).
        A key of ``events`` reads every agent's (``events/**``)."""
        sub = Subscription(
            self.session, keys_mod.widen_events(keyexpr), kind="raw", callback=callback, queue=queue
        )
        self._closeables.append(sub)
        return sub

    def subscriptions(self) -> list[Subscription]:
        """The subscriptions open on this bus."""
        return [o for o in self._closeables if isinstance(o, Subscription)]

    # -- liveliness ------------------------------------------------------------------------
    def declare_alive(self, agent: str) -> None:
        """Declare the liveliness token ``terresoro/<robot>/alive/<agent>`` and answer
        ``terresoro/<robot>/info/<agent>`` with host, pid and version."""
        info = {
            "agent": agent,
            "robot": self.keys.robot,
            "host": self.cfg.host_name,
            "pid": os.getpid(),
            "version": _VERSION,
            "started": time.time(),
        }
        payload = msgpack.packb(info)
        info_key = self.keys.info(agent)

        def on_query(query: zenoh.Query) -> None:
            query.reply(info_key, payload)

        # The queryable first: whoever sees the token can ask at once (`terresoro agents`).
        q = self.session.declare_queryable(info_key, on_query)
        token = self.session.liveliness().declare_token(self.keys.alive(agent))
        self._closeables.extend([token, q])

    def alive_agents(self, robot: str = "*", timeout: float = 1.0) -> list[dict[str, Any]]:
        """The agents alive now: one map per token (agent, robot, host, pid, version)."""
        found: dict[str, dict[str, Any]] = {}
        for reply in self.session.liveliness().get(
            f"{keys_mod.PREFIX}/{robot}/alive/*", timeout=timeout
        ):
            if reply.ok is None:
                continue
            key = str(reply.ok.key_expr)
            parts = key.split("/")
            found[key] = {"agent": parts[-1], "robot": parts[1], "key": key}
        for entry in found.values():
            info_key = f"{keys_mod.PREFIX}/{entry['robot']}/info/{entry['agent']}"
            for reply in self.session.get(info_key, timeout=timeout):
                if reply.ok is None:
                    continue
                try:
                    entry.update(msgpack.unpackb(reply.ok.payload.to_bytes()))
                except Exception:
                    pass
        return sorted(found.values(), key=lambda e: (e["robot"], e["agent"]))

    def is_alive(self, agent: str, timeout: float = 0.3) -> bool:
        """Whether an agent named ``agent`` (of any robot) is alive now; False when the
        bus cannot tell (a lost router, a closing session)."""
        try:
            return any(a["agent"] == agent for a in self.alive_agents(timeout=timeout))
        except Exception:
            return False

    def watch_alive(self, agent: str, callback: Callable[[bool], None]) -> Any:
        """Call ``callback(True)`` when ``agent`` of this robot appears, ``False`` when it
        goes (process killed, network lost). Already present agents are reported at once."""

        def on_sample(sample: zenoh.Sample) -> None:
            alive = sample.kind == zenoh.SampleKind.PUT
            # Hand off: user code must not run on Zenoh's thread.
            threading.Thread(target=callback, args=(alive,), daemon=True).start()

        sub = self.session.liveliness().declare_subscriber(
            self.keys.alive(agent), on_sample, history=True
        )
        self._closeables.append(sub)
        return sub

    # -- queries ---------------------------------------------------------------------------
    def serve(self, key: str, handler: Callable[[dict], dict]) -> Any:
        """Answer queries on ``key`` with ``handler(request_map) -> reply_map`` (msgpack).

        The handler runs on Zenoh's thread: keep it short (set a flag, read a counter).
        """

        def on_query(query: zenoh.Query) -> None:
            request: dict = {}
            if query.payload is not None:
                try:
                    request = msgpack.unpackb(query.payload.to_bytes(), raw=False)
                    if not isinstance(request, dict):
                        raise ValueError("request must be a map")
                except Exception as e:
                    query.reply_err(msgpack.packb({"error": f"bad request: {e}"}))
                    return
            try:
                reply = handler(request)
            except Exception as e:
                log.exception("query handler on %s failed", key)
                query.reply_err(msgpack.packb({"error": str(e)}))
                return
            query.reply(key, msgpack.packb(reply, use_bin_type=True))

        q = self.session.declare_queryable(key, on_query)
        self._closeables.append(q)
        return q

    def query(self, key: str, request: dict | None = None, timeout: float = 2.0) -> list[dict]:
        """Send a query; return the decoded replies (error replies as ``{"error": ...}``)."""
        payload = msgpack.packb(request, use_bin_type=True) if request is not None else None
        out = []
        for reply in self.session.get(key, payload=payload, timeout=timeout):
            sample = reply.ok if reply.ok is not None else reply.err
            try:
                value = msgpack.unpackb(sample.payload.to_bytes(), raw=False)
            except Exception as e:
                value = {"error": f"undecodable reply: {e}"}
            out.append(value)
        return out

    def close(self) -> None:
        """Undeclare everything and close the session (idempotent)."""
        # Subscriptions first (they finish the sample in hand), publishers last: a callback
        # still running publishes through a live publisher, not into an undeclared one.
        ordered = [o for o in reversed(self._closeables) if not isinstance(o, TypedPublisher)]
        ordered += [o for o in reversed(self._closeables) if isinstance(o, TypedPublisher)]
        for obj in ordered:
            try:
                if isinstance(obj, (TypedPublisher, Subscription)):
                    obj.close()
                else:
                    obj.undeclare()
            except Exception:
                pass
        self._closeables.clear()
        try:
            self.session.close()
        except Exception:
            pass

    def __enter__(self) -> Bus:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
