"""``python -m services.library``: the primitive store over HTTP (uvicorn)."""

from __future__ import annotations

import argparse
import logging
import sys

import uvicorn

from services.library.app import create_app
from services.library.db import NotMigratedError
from services.library.settings import add_arguments, from_args

log = logging.getLogger("graspcycle.library")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m services.library", description=__doc__)
    add_arguments(parser)
    settings = from_args(parser.parse_args(argv))
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    try:
        app = create_app(settings)
    except NotMigratedError as exc:
        log.error("%s", exc)
        return 2
    uvicorn.run(app, host=settings.host, port=settings.port, log_level="warning", access_log=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
