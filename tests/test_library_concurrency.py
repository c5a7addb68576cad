"""The library under concurrent load and crashes, against real servers (child processes)."""

from __future__ import annotations

import sqlite3
import threading
import time
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from grasp.taxonomy import reference_parameters
from services.library.app import BOOTSTRAP_TOKEN_NAME
from services.library.auth import ensure_token
from services.library.db import Database
from services.library.testing import LibraryServer, database_for_test, new_token

PAYLOAD = {
    "grasp_type": "tripod",
    "fingers": [0, 1, 2],
    "volar": False,
    "hand_model": "armar3b_hand",
    "vsg": reference_parameters("tripod").to_dict(),
    "dmp": {"weights": [0.1, 0.2]},
}
PRIMITIVE = {"grasp_type": "tripod", "fingers": [0, 1, 2], "volar": False, "hand_model": "armar3b_hand"}


@pytest.fixture(scope="module", params=["sqlite", "postgres"])
def servers(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Iterator[list[LibraryServer]]:
    """Two server processes sharing one database, migrated and given their token first, started together."""
    data_dir = tmp_path_factory.mktemp(f"conc-{request.param}")
    with database_for_test(request.param, data_dir) as url:
        token = new_token()
        db = Database(url)
        db.upgrade()
        with db.write() as session:
            ensure_token(session, BOOTSTRAP_TOKEN_NAME, token, ["admin"])
        db.close()
        pair = [LibraryServer(data_dir, database_url=url, token=token) for _ in range(2)]
        for server in pair:
            server.launch()
        for server in pair:
            server.wait_ready()
        yield pair
        for server in pair:
            server.stop()


def create_primitive(server: LibraryServer, **extra: Any) -> str:
    name = f"tripod-{uuid.uuid4().hex[:10]}"
    r = httpx.post(f"{server.url}/v1/primitives", headers=server.headers, json=PRIMITIVE | {"name": name} | extra)
    assert r.status_code == 201, r.text
    return name


def test_eight_writers_get_gapless_version_numbers(servers: list[LibraryServer]) -> None:
    writers, per_writer = 8, 200
    name = create_primitive(servers[0])
    numbers: list[list[int]] = [[] for _ in range(writers)]
    errors: list[str] = []

    def write(w: int) -> None:
        server = servers[w % len(servers)]
        with httpx.Client(base_url=server.url, headers=server.headers, timeout=60) as client:
            for i in range(per_writer):
                r = client.post(
                    f"/v1/primitives/{name}/versions",
                    json={"payload": PAYLOAD | {"dmp": {"writer": w, "i": i}}, "producer": f"writer{w}"},
                )
                if r.status_code != 201:
                    errors.append(r.text)
                    return
                numbers[w].append(r.json()["number"])

    threads = [threading.Thread(target=write, args=(w,)) for w in range(writers)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors[:3]
    for got in numbers:
        assert got == sorted(got)  # each writer sees its own numbers increase
    total = writers * per_writer
    assert sorted(n for got in numbers for n in got) == list(range(1, total + 1))
    listed, cursor = [], None
    with httpx.Client(base_url=servers[1].url, headers=servers[1].headers) as client:
        while True:
            page = client.get(
                f"/v1/primitives/{name}/versions", params={"limit": 200} | ({"cursor": cursor} if cursor else {})
            ).json()
            listed += [v["number"] for v in page["items"]]
            if (cursor := page["next_cursor"]) is None:
                break
        assert listed == list(range(1, total + 1))
        assert client.get(f"/v1/primitives/{name}").json()["latest_version"] == total


def test_optimistic_concurrency_has_one_winner(servers: list[LibraryServer]) -> None:
    name = create_primitive(servers[0])
    etag = httpx.get(f"{servers[0].url}/v1/primitives/{name}", headers=servers[0].headers).headers["etag"]
    contenders = 8
    barrier = threading.Barrier(contenders)
    statuses: list[int] = []

    def patch(i: int) -> None:
        server = servers[i % len(servers)]
        with httpx.Client(base_url=server.url, timeout=30) as client:
            barrier.wait()
            r = client.patch(
                f"/v1/primitives/{name}",
                content=f'{{"description":"writer {i}"}}',
                headers=server.headers | {"If-Match": etag, "Content-Type": "application/merge-patch+json"},
            )
            statuses.append(r.status_code)

    threads = [threading.Thread(target=patch, args=(i,)) for i in range(contenders)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sorted(statuses) == [200] + [412] * (contenders - 1)


def test_pagination_is_stable_under_concurrent_inserts(servers: list[LibraryServer]) -> None:
    tag = f"page{uuid.uuid4().hex[:8]}"
    before = [create_primitive(servers[0], tags=[tag]) for _ in range(30)]
    stop = threading.Event()
    inserted: list[str] = []

    def insert() -> None:
        while not stop.is_set():
            inserted.append(create_primitive(servers[1], tags=[tag]))

    inserter = threading.Thread(target=insert)
    inserter.start()
    try:
        seen, cursor = [], None
        with httpx.Client(base_url=servers[0].url, headers=servers[0].headers) as client:
            while True:
                page = client.get(
                    "/v1/primitives", params={"tag": tag, "limit": 4} | ({"cursor": cursor} if cursor else {})
                ).json()
                seen += [p["name"] for p in page["items"]]
                time.sleep(0.02)
                if (cursor := page["next_cursor"]) is None or len(seen) > 200:
                    break
    finally:
        stop.set()
        inserter.join()
    assert inserted, "the inserter made nothing while the reader paged"
    assert len(seen) == len(set(seen))
    assert seen[:30] == before
    assert seen[30:] == inserted[: len(seen) - 30]


def test_sigkill_mid_burst_loses_no_acknowledged_write(tmp_path: Path) -> None:
    server = LibraryServer(tmp_path)
    server.start()
    name = create_primitive(server)
    acknowledged: dict[int, str] = {}
    lock = threading.Lock()
    stop = threading.Event()

    def burst(w: int) -> None:
        with httpx.Client(base_url=server.url, headers=server.headers, timeout=10) as client:
            for i in range(100_000):
                if stop.is_set():
                    return
                try:
                    r = client.post(
                        f"/v1/primitives/{name}/versions",
                        json={"payload": PAYLOAD | {"dmp": {"w": w, "i": i}}, "producer": "burst"},
                    )
                except httpx.HTTPError:
                    return
                if r.status_code == 201:
                    with lock:
                        acknowledged[r.json()["number"]] = r.json()["content_sha256"]

    threads = [threading.Thread(target=burst, args=(w,)) for w in range(4)]
    for t in threads:
        t.start()
    deadline = time.monotonic() + 20
    while len(acknowledged) < 100 and time.monotonic() < deadline:
        time.sleep(0.01)
    server.kill()
    stop.set()
    for t in threads:
        t.join()
    assert len(acknowledged) >= 100
    with sqlite3.connect(tmp_path / "library.db") as conn:
        assert conn.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    server.start()
    try:
        stored: dict[int, str] = {}
        cursor = None
        with httpx.Client(base_url=server.url, headers=server.headers) as client:
            while True:
                page = client.get(
                    f"/v1/primitives/{name}/versions", params={"limit": 200} | ({"cursor": cursor} if cursor else {})
                ).json()
                stored |= {v["number"]: v["content_sha256"] for v in page["items"]}
                if (cursor := page["next_cursor"]) is None:
                    break
            assert (
                client.post(
                    f"/v1/primitives/{name}/versions",
                    json={"payload": PAYLOAD | {"dmp": {"after": "restart"}}, "producer": "burst"},
                ).status_code
                == 201
            )
    finally:
        server.stop()
    assert {n: stored.get(n) for n in acknowledged} == acknowledged
    assert sorted(stored) == list(range(1, len(stored) + 1))
    with sqlite3.connect(tmp_path / "library.db") as conn:
        assert conn.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
