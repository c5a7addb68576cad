"""Zenoh helpers: sessions, an in-process router, typed pub/sub and queries, liveliness.

Clients connect to a router by explicit endpoint with multicast scouting off (DESIGN §3).
Subscribers and queryables never raise into zenoh: a message that fails to decode is
counted and dropped (logged once per source and rate), and a callback that raises is
logged and counted, so a service keeps running on bad input (DESIGN §4, §7).
"""

from __future__ import annotations

import json
import logging
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Generic, TypeVar

import zenoh

from proto.errors import DecodeError
from proto.message import Message

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
"""Where ``graspcycle up`` runs its router and where clients look by default."""

M = TypeVar("M", bound=Message)
R = TypeVar("R", bound=Message)

log = logging.getLogger("proto.bus")


@dataclass(frozen=True)
class Credentials:
    """Zenoh user/password authentication (usrpwd) for clients and the router."""

    user: str
    password: str


def session_config(
    mode: str = "client",
    connect: Sequence[str] = (),
    listen: Sequence[str] = (),
    credentials: Credentials | None = None,
    credentials_file: str | None = None,
) -> zenoh.Config:
    """A zenoh config with multicast scouting off and explicit endpoints.

    A client retries its router forever, so services start in any order and reconnect
    after a router restart. A router given ``credentials_file`` (``user:password`` lines)
    only accepts sessions that authenticate with one of them.
    """
    if mode not in ("client", "peer", "router"):
        raise ValueError(f"zenoh mode must be client, peer or router, got {mode!r}")
    config = zenoh.Config()
    config.insert_json5("mode", json.dumps(mode))
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("scouting/gossip/enabled", "false" if mode == "client" else "true")
    if connect:
        config.insert_json5("connect/endpoints", json.dumps(list(connect)))
        config.insert_json5("connect/timeout_ms", "-1" if mode == "client" else "0")
        config.insert_json5("connect/exit_on_failure", "false")
    if listen:
        config.insert_json5("listen/endpoints", json.dumps(list(listen)))
    if credentials is not None:
        config.insert_json5(
            "transport/auth/usrpwd",
            json.dumps({"user": credentials.user, "password": credentials.password}),
        )
    if credentials_file is not None:
        config.insert_json5("transport/auth/usrpwd/dictionary_file", json.dumps(credentials_file))
    return config


def open_session(
    endpoints: Sequence[str] = (DEFAULT_ENDPOINT,),
    credentials: Credentials | None = None,
) -> zenoh.Session:
    """Open a client session to the router(s) at ``endpoints``."""
    if not endpoints:
        raise ValueError("at least one router endpoint is needed, e.g. tcp/127.0.0.1:7447")
    return zenoh.open(session_config("client", connect=endpoints, credentials=credentials))


class Router:
    """An in-process zenoh router listening on ``endpoints`` (used by ``graspcycle up`` and tests)."""

    def __init__(self, endpoints: Sequence[str] = (DEFAULT_ENDPOINT,), credentials_file: str | None = None):
        self.endpoints = list(endpoints)
        self._credentials_file = credentials_file
        self.session: zenoh.Session | None = None

    def start(self) -> "Router":
        self.session = zenoh.open(
            session_config("router", listen=self.endpoints, credentials_file=self._credentials_file)
        )
        return self

    def stop(self) -> None:
        if self.session is not None:
            self.session.close()
            self.session = None

    def __enter__(self) -> "Router":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


@dataclass
class Counters:
    """Health counters of one service: messages in, out, dropped (thread-safe)."""

    messages_in: int = 0
    messages_out: int = 0
    dropped: int = 0
    errors: int = 0
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False, compare=False)

    def add(self, name: str, n: int = 1) -> None:
        with self._lock:
            setattr(self, name, getattr(self, name) + n)


class DropLog:
    """Logs a dropped message once per source, then at most once per ``interval_s`` with a count."""

    def __init__(self, logger: logging.Logger, interval_s: float = 10.0):
        self._logger = logger
        self._interval_s = interval_s
        self._last: dict[str, tuple[float, int]] = {}
        self._lock = threading.Lock()

    def drop(self, source: str, reason: str) -> None:
        now = time.monotonic()
        with self._lock:
            last, suppressed = self._last.get(source, (-float("inf"), 0))
            if now - last < self._interval_s:
                self._last[source] = (last, suppressed + 1)
                return
            self._last[source] = (now, 0)
        more = f" ({suppressed} more dropped since last report)" if suppressed else ""
        self._logger.warning("dropped message on %s: %s%s", source, reason, more)


class Publisher(Generic[M]):
    """Publishes typed messages on one key, numbering them with ``seq``."""

    def __init__(self, session: zenoh.Session, key: str, counters: Counters | None = None, express: bool = False):
        self.key = key
        self._publisher = session.declare_publisher(key, express=express)
        self._counters = counters
        self._seq = 0
        self._lock = threading.Lock()

    def put(self, message: M) -> None:
        """Validate, number and publish ``message`` (raises DecodeError if it is invalid)."""
        with self._lock:
            message.seq = self._seq
            self._seq += 1
        self._publisher.put(message.encode())
        if self._counters is not None:
            self._counters.add("messages_out")

    def undeclare(self) -> None:
        self._publisher.undeclare()


def subscribe(
    session: zenoh.Session,
    key: str,
    message_type: type[M],
    callback: Callable[[M, str], None],
    counters: Counters | None = None,
    drops: DropLog | None = None,
) -> zenoh.Subscriber:
    """Subscribe to ``key``; ``callback(message, key)`` gets only valid messages of the type.

    Bad messages are counted (``dropped``) and logged once per source and rate; an
    exception in the callback is logged and counted (``errors``), never raised.
    """
    drops = drops or DropLog(log)

    def on_sample(sample: zenoh.Sample) -> None:
        source = str(sample.key_expr)
        try:
            message = message_type.decode(sample.payload.to_bytes())
        except DecodeError as exc:
            if counters is not None:
                counters.add("dropped")
            drops.drop(source, str(exc))
            return
        if counters is not None:
            counters.add("messages_in")
        try:
            callback(message, source)
        except Exception:  # a handler bug must not kill the zenoh callback thread
            if counters is not None:
                counters.add("errors")
            log.exception("handler for %s failed on message from %s", message_type.TYPE, source)

    return session.declare_subscriber(key, on_sample)


class QueryError(RuntimeError):
    """A query got no reply, an error reply, or a reply of the wrong type."""


def serve(
    session: zenoh.Session,
    key: str,
    request_type: type[M],
    handler: Callable[[M], Message],
    counters: Counters | None = None,
    drops: DropLog | None = None,
) -> zenoh.Queryable:
    """Declare a queryable on ``key`` answering typed requests with ``handler``'s message.

    A request that fails to decode gets an error reply saying why; a handler exception
    is logged and answered with an error reply. The service keeps running either way.
    """
    drops = drops or DropLog(log)

    def on_query(query: zenoh.Query) -> None:
        source = str(query.key_expr)
        try:
            payload = query.payload.to_bytes() if query.payload is not None else b""
            request = request_type.decode(payload)
        except DecodeError as exc:
            if counters is not None:
                counters.add("dropped")
            drops.drop(source, str(exc))
            query.reply_err(f"bad {request_type.TYPE} request: {exc}".encode())
            return
        if counters is not None:
            counters.add("messages_in")
        try:
            reply = handler(request)
            query.reply(query.key_expr, reply.encode())
        except Exception as exc:
            if counters is not None:
                counters.add("errors")
            log.exception("query handler on %s failed", source)
            query.reply_err(f"{type(exc).__name__}: {exc}".encode())

    return session.declare_queryable(key, on_query)


def request(
    session: zenoh.Session,
    key: str,
    message: Message,
    reply_type: type[R],
    timeout_s: float = 5.0,
) -> R:
    """Send ``message`` to the queryable on ``key`` and return its typed reply."""
    replies = session.get(key, payload=message.encode(), timeout=timeout_s)
    for reply in replies:
        if reply.ok is not None:
            try:
                return reply_type.decode(reply.ok.payload.to_bytes())
            except DecodeError as exc:
                raise QueryError(f"reply on {key} is not a valid {reply_type.TYPE}: {exc}") from exc
        raise QueryError(f"{key}: {reply.err.payload.to_bytes().decode(errors='replace')}")
    raise QueryError(f"no reply on {key} within {timeout_s} s (is the service running?)")


def liveliness_token(session: zenoh.Session, key: str) -> zenoh.LivelinessToken:
    """Declare a liveliness token: the service is alive while the session holds it."""
    return session.liveliness().declare_token(key)


def alive(session: zenoh.Session, key_expr: str, timeout_s: float = 2.0) -> set[str]:
    """The last key segment of every live token matching ``key_expr`` (service names)."""
    names = set()
    for reply in session.liveliness().get(key_expr, timeout=timeout_s):
        if reply.ok is not None:
            names.add(str(reply.ok.key_expr).rsplit("/", 1)[-1])
    return names


def wait_alive(
    session: zenoh.Session, key_expr: str, names: Iterable[str], timeout_s: float = 30.0
) -> set[str]:
    """Wait until every service in ``names`` holds a token under ``key_expr``; return the live set."""
    wanted = set(names)
    deadline = time.monotonic() + timeout_s
    while True:
        live = alive(session, key_expr, timeout_s=1.0)
        if wanted <= live or time.monotonic() > deadline:
            return live
        time.sleep(0.1)
