"""The runner every service uses: config, logging, signals, liveliness, health counters.

A service is a function ``run(service: Service) -> None`` that declares its publishers
and subscribers on ``service.session`` and returns when ``service.stopping`` is set.
:func:`main` parses the common flags (each also read from a ``GC_*`` environment
variable), opens the zenoh session, declares the liveliness token
``gc/{robot}/alive/{name}``, publishes :class:`proto.ServiceStatus` on
``gc/{robot}/status/{name}`` every second and stops cleanly on SIGINT or SIGTERM.

A service whose compiled parts need warming up names them to :func:`main` (``warm_ups``); they
compile in the background while it already answers, and its status says ``ready`` only once all
have finished, so that a client (``graspcycle demo``, the fault scenarios) can wait for it instead
of starting a demonstration that a compiling process would see only in part.
"""

from __future__ import annotations

import argparse
import gc
import logging
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import zenoh

from proto import ServiceStatus, bus, keys

log = logging.getLogger("services")

STATUS_PERIOD_S = 1.0


@dataclass
class ServiceConfig:
    """Settings common to every service (flags, else ``GC_*`` variables, else defaults)."""

    name: str
    robot: str = keys.DEFAULT_ROBOT
    router: list[str] = field(default_factory=lambda: [bus.DEFAULT_ENDPOINT])
    data_dir: Path = Path("data")
    log_level: str = "INFO"
    recording_id: str = ""
    rerun: str = "none"
    zenoh_user: str = ""
    zenoh_password: str = ""
    extra: argparse.Namespace = field(default_factory=argparse.Namespace)

    @property
    def credentials(self) -> bus.Credentials | None:
        if not self.zenoh_user:
            return None
        return bus.Credentials(self.zenoh_user, self.zenoh_password)


def _env(name: str, default: str) -> str:
    return os.environ.get(f"GC_{name}", default)


def parse_config(
    name: str,
    argv: Sequence[str] | None = None,
    add_arguments: Callable[[argparse.ArgumentParser], None] | None = None,
    description: str | None = None,
) -> ServiceConfig:
    """Parse the common flags plus the service's own (``add_arguments``)."""
    parser = argparse.ArgumentParser(prog=f"python -m services.{name}", description=description)
    parser.add_argument("--robot", default=_env("ROBOT", keys.DEFAULT_ROBOT), help="robot name [GC_ROBOT]")
    parser.add_argument(
        "--router",
        default=_env("ROUTER", bus.DEFAULT_ENDPOINT),
        help="zenoh router endpoint(s), comma separated [GC_ROUTER]",
    )
    parser.add_argument("--data-dir", default=_env("DATA_DIR", "data"), help="data folder [GC_DATA_DIR]")
    parser.add_argument("--log-level", default=_env("LOG_LEVEL", "INFO"), help="log level [GC_LOG_LEVEL]")
    parser.add_argument(
        "--recording-id", default=_env("RECORDING_ID", ""), help="shared Rerun recording id [GC_RECORDING_ID]"
    )
    parser.add_argument(
        "--rerun",
        default=_env("RERUN", "none"),
        help="where to log dashboards: none, a gRPC URL (rerun+http://…/proxy) or an .rrd path [GC_RERUN]",
    )
    if add_arguments is not None:
        add_arguments(parser)
    args = parser.parse_args(argv)
    keys.robot_prefix(args.robot)
    common = {"robot", "router", "data_dir", "log_level", "recording_id", "rerun"}
    extra = argparse.Namespace(**{k: v for k, v in vars(args).items() if k not in common})
    return ServiceConfig(
        name=name,
        robot=args.robot,
        router=[e.strip() for e in args.router.split(",") if e.strip()],
        data_dir=Path(args.data_dir),
        log_level=args.log_level.upper(),
        recording_id=args.recording_id,
        rerun=args.rerun,
        zenoh_user=_env("ZENOH_USER", ""),
        zenoh_password=_env("ZENOH_PASSWORD", ""),
        extra=extra,
    )


class Service:
    """A running service: its zenoh session, counters, liveliness token and stop flag."""

    def __init__(self, config: ServiceConfig, warming: Iterable[str] = ()):
        self.config = config
        self.name = config.name
        self.robot = config.robot
        self.counters = bus.Counters()
        self.stopping = threading.Event()
        self.log = logging.getLogger(f"services.{config.name}")
        self.drops = bus.DropLog(self.log)
        self.detail: dict = {}
        self.warming: set[str] = set(warming)
        """Warm-ups still running (:func:`warm_up_in_background`); the service is ready without any."""
        self._started = time.monotonic()
        self.session: zenoh.Session = bus.open_session(config.router, config.credentials)
        self._token = bus.liveliness_token(self.session, keys.alive(self.name, self.robot))
        self._status = bus.Publisher(self.session, keys.status(self.name, self.robot))
        self._status_thread = threading.Thread(target=self._publish_status, name="status", daemon=True)
        self._status_thread.start()

    def publisher(self, key: str) -> bus.Publisher:
        """A typed publisher that counts into this service's health counters."""
        return bus.Publisher(self.session, key, self.counters)

    def subscribe(self, key: str, message_type, callback):
        """Subscribe with drop counting and rate-limited drop logs (see :func:`proto.bus.subscribe`)."""
        return bus.subscribe(self.session, key, message_type, callback, self.counters, self.drops)

    def serve(self, key: str, request_type, handler):
        """Declare a typed queryable (see :func:`proto.bus.serve`)."""
        return bus.serve(self.session, key, request_type, handler, self.counters, self.drops)

    def status(self) -> ServiceStatus:
        c = self.counters
        return ServiceStatus(
            service=self.name,
            messages_in=c.messages_in,
            messages_out=c.messages_out,
            dropped=c.dropped,
            uptime_s=time.monotonic() - self._started,
            ready=not self.warming,
            detail=dict(self.detail, errors=c.errors, warming=sorted(self.warming)),
        )

    def _publish_status(self) -> None:
        while not self.stopping.wait(STATUS_PERIOD_S):
            try:
                self._status.put(self.status())
            except Exception:  # the session may be closing
                self.log.debug("status publish failed", exc_info=True)

    def close(self) -> None:
        self.stopping.set()
        self._status_thread.join(timeout=2 * STATUS_PERIOD_S)
        self._token.undeclare()
        self.session.close()


def freeze_startup_objects() -> None:
    """Move every object alive after start-up (modules, zenoh, SQLAlchemy's and pydantic's
    machinery, the library's app: over 100,000) to the collector's permanent generation.

    A full collection otherwise walks them all, 25–50 ms with the process's threads stopped,
    several times a second under load (the library's POST p99 tail came from it). Frozen, a full
    collection walks only what the service created since (Python's ``gc.freeze`` documentation).
    """
    gc.collect()
    gc.freeze()


def warm_up_in_background(service: Service, what: str, warm_up: Callable[[], float]) -> threading.Thread:
    """Run ``warm_up`` (it returns its wall time, s) in a daemon thread and log how long it
    took. The compiled (numba) parts of ``grasp/`` compile at their first use, 5–90 s on a fresh
    install, or load from numba's cache in about a second; warmed up at start, a service's first
    request does not wait for the compiler. ``what`` is in ``service.warming`` until it has
    finished. A failure is logged, never raised: the service works without, only its first
    request is slow."""
    service.warming.add(what)

    def target() -> None:
        try:
            service.log.info("%s warmed up in %.1f s", what, warm_up())
        except Exception:  # noqa: BLE001 - the warm-up must never stop the service
            service.log.exception("warming up %s failed (its first use will compile it)", what)
        finally:
            service.warming.discard(what)

    thread = threading.Thread(target=target, name=f"warm-up {what}", daemon=True)
    thread.start()
    return thread


def main(
    name: str,
    run: Callable[[Service], None],
    argv: Sequence[str] | None = None,
    add_arguments: Callable[[argparse.ArgumentParser], None] | None = None,
    description: str | None = None,
    warm_ups: Mapping[str, Callable[[], float]] | None = None,
) -> int:
    """Entry point of ``python -m services.<name>``: parse config, start the ``warm_ups`` (what →
    a function returning its wall time, s) in the background, run, stop on a signal."""
    config = parse_config(name, argv, add_arguments, description)
    logging.basicConfig(
        level=config.log_level,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
        stream=sys.stderr,
    )
    logging.getLogger("httpx").setLevel(max(logging.WARNING, logging.getLevelName(config.log_level)))
    warm_ups = dict(warm_ups or {})
    service = Service(config, warming=warm_ups)
    for what, warm_up in warm_ups.items():
        warm_up_in_background(service, what, warm_up)

    def on_signal(signum: int, _frame: object) -> None:
        service.log.info("received %s, stopping", signal.Signals(signum).name)
        service.stopping.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    service.log.info("started (robot %s, router %s)", config.robot, ",".join(config.router))
    freeze_startup_objects()
    try:
        run(service)
    finally:
        service.close()
        service.log.info("stopped")
    return 0
