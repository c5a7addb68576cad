"""``python -m services.library``: the primitive store over HTTP (uvicorn), on the bus.

Runs under ``services.base`` (config, logging, signals, liveliness, status counters) and
publishes every committed change as a LibraryEvent on ``gc/library/events``. The database
is checked (migration, bootstrap token) before the bus is joined, so a database that
needs migrating fails at once, with the command that migrates it, and exit status 2.
"""

from __future__ import annotations

import contextlib
import logging
import sys
import threading
from collections.abc import Iterator

import uvicorn
from fastapi import FastAPI

from proto import keys
from services import base
from services.library.app import create_app
from services.library.db import NotMigratedError
from services.library.events import ZenohEvents
from services.library.settings import LibrarySettings, add_arguments, from_config

log = logging.getLogger("services.library")


class _Server(uvicorn.Server):
    """uvicorn without signal handlers of its own: ``services.base`` owns SIGINT and SIGTERM.

    uvicorn's handlers would treat a second SIGINT (Ctrl-C reaches the library both from the
    terminal and from ``graspcycle up`` forwarding it) as "force exit" and cancel the lifespan
    in the middle of the shutdown, which prints a CancelledError traceback; here the service's
    ``stopping`` event alone ends the server, gracefully, however many signals arrive.
    """

    @contextlib.contextmanager
    def capture_signals(self) -> Iterator[None]:
        yield


def serve(app: FastAPI, settings: LibrarySettings, service: base.Service) -> None:
    """Publish the app's events through ``service`` and serve HTTP until the service stops."""
    writer = app.state.writer
    writer.events = ZenohEvents(service.publisher(keys.library_events()))
    server = _Server(uvicorn.Config(app, host=settings.host, port=settings.port, log_level="warning", access_log=False))

    def watch() -> None:
        while not service.stopping.wait(0.2):
            service.detail.update(write_batches=writer.batches, writes=writer.units)
        server.should_exit = True

    threading.Thread(target=watch, name="stop-watch", daemon=True).start()
    service.log.info("serving on http://%s:%d (%s)", settings.host, settings.port, app.state.db.engine.dialect.name)
    try:
        server.run()
    finally:
        writer.close()
        app.state.db.close()


def main(argv: list[str] | None = None) -> int:
    config = base.parse_config("library", argv, add_arguments, __doc__)
    settings = from_config(config)
    logging.basicConfig(
        level=config.log_level, format="%(asctime)s %(levelname)s %(name)s: %(message)s", stream=sys.stderr
    )
    logging.getLogger("alembic").setLevel(logging.WARNING)
    try:
        app = create_app(settings)
    except NotMigratedError as exc:
        log.error("%s", exc)
        return 2
    return base.main("library", lambda service: serve(app, settings, service), argv, add_arguments, __doc__)


if __name__ == "__main__":
    sys.exit(main())
