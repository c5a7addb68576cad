"""Behaviour of the library HTTP API (in process), on SQLite and on PostgreSQL."""

from __future__ import annotations

import datetime as dt
import json
import os
import subprocess
import sys
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient
from sqlalchemy import select
from typer.testing import CliRunner

from grasp.taxonomy import reference_parameters
from services.library import cli, store
from services.library.app import create_app
from services.library.auth import create_token
from services.library.db import Database, NotMigratedError, sqlite_url
from services.library.models import IdempotencyKey, utc_now
from services.library.settings import LibrarySettings
from services.library.testing import database_for_test, new_token

PAYLOAD = {
    "grasp_type": "pinch",
    "fingers": [0, 1],
    "volar": False,
    "hand_model": "armar3b_hand",
    "vsg": reference_parameters("pinch").to_dict(),
    "dmp": {"weights": [0.0, 0.5, -0.25], "tau_s": 1.2},
}


class RecordingSink:
    """Collects what the app publishes after each commit."""

    def __init__(self) -> None:
        self.events: list[dict[str, Any]] = []

    def publish(self, entries: list[dict[str, Any]]) -> None:
        self.events.extend(entries)


@pytest.fixture(scope="module", params=["sqlite", "postgres"])
def database_url(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    with database_for_test(request.param, tmp_path_factory.mktemp("library")) as url:
        yield url


class Library:
    def __init__(self, app: FastAPI, sink: RecordingSink, tokens: dict[str, str]) -> None:
        self.app, self.sink, self.tokens = app, sink, tokens
        self.client = TestClient(app, raise_server_exceptions=False)

    def h(self, scope: str = "admin", **extra: str) -> dict[str, str]:
        return {"Authorization": f"Bearer {self.tokens[scope]}", **extra}

    def primitive(self, **overrides: Any) -> dict[str, Any]:
        body = {
            "name": f"pinch-{uuid.uuid4().hex[:10]}",
            "grasp_type": "pinch",
            "fingers": [0, 1],
            "volar": False,
            "hand_model": "armar3b_hand",
            "tags": ["test"],
        } | overrides
        r = self.client.post("/v1/primitives", headers=self.h(), json=body)
        assert r.status_code == 201, r.text
        return r.json()

    def version(self, name: str, **payload_overrides: Any) -> Any:
        return self.client.post(
            f"/v1/primitives/{name}/versions",
            headers=self.h(),
            json={"payload": PAYLOAD | payload_overrides, "producer": "learner"},
        )


@pytest.fixture(scope="module")
def lib(database_url: str) -> Iterator[Library]:
    sink = RecordingSink()
    boot = new_token()
    app = create_app(LibrarySettings(database_url=database_url, auto_migrate=True, bootstrap_token=boot), events=sink)
    tokens = {"admin": boot}
    with app.state.db.write() as session:
        for scope in ("read", "write"):
            tokens[scope] = create_token(session, f"{scope}-{uuid.uuid4().hex[:6]}", [scope])[1]
    yield Library(app, sink, tokens)
    app.state.db.close()


def merge_patch_headers(lib: Library, etag: str | None) -> dict[str, str]:
    extra = {"Content-Type": "application/merge-patch+json"}
    if etag is not None:
        extra["If-Match"] = etag
    return lib.h(**extra)


# -- primitives --------------------------------------------------------------------------
def test_create_get_with_etag_and_not_modified(lib: Library) -> None:
    p = lib.primitive(description="two-finger pinch")
    r = lib.client.get(f"/v1/primitives/{p['name']}", headers=lib.h("read"))
    assert r.status_code == 200 and r.json()["description"] == "two-finger pinch"
    etag = r.headers["etag"]
    assert (
        lib.client.get(f"/v1/primitives/{p['name']}", headers=lib.h("read", **{"If-None-Match": etag})).status_code
        == 304
    )
    again = lib.client.post(
        "/v1/primitives",
        headers=lib.h(),
        json={k: p[k] for k in ("name", "grasp_type", "fingers", "volar", "hand_model")},
    )
    assert again.status_code == 409 and again.headers["content-type"] == "application/problem+json"


def test_list_filters_and_cursor_pagination(lib: Library) -> None:
    tag = f"t{uuid.uuid4().hex[:8]}"
    made = [lib.primitive(tags=[tag], volar=i % 2 == 0, fingers=[0, 1] if i < 3 else [0, 1, 2]) for i in range(7)]
    seen, cursor = [], None
    while True:
        params: dict[str, Any] = {"tag": tag, "limit": 2} | ({"cursor": cursor} if cursor else {})
        page = lib.client.get("/v1/primitives", headers=lib.h("read"), params=params).json()
        seen += [p["name"] for p in page["items"]]
        cursor = page["next_cursor"]
        if cursor is None:
            break
    assert seen == [p["name"] for p in made]
    volar = lib.client.get("/v1/primitives", headers=lib.h("read"), params={"tag": tag, "volar": "true"}).json()[
        "items"
    ]
    assert [p["name"] for p in volar] == [p["name"] for i, p in enumerate(made) if i % 2 == 0]
    middle = lib.client.get("/v1/primitives", headers=lib.h("read"), params={"tag": tag, "fingers": [2, 0]}).json()[
        "items"
    ]
    assert [p["name"] for p in middle] == [p["name"] for p in made[3:]]
    other = lib.client.get("/v1/primitives", headers=lib.h("read"), params={"tag": tag, "grasp_type": "tripod"}).json()
    assert other["items"] == []
    assert lib.client.get("/v1/primitives", headers=lib.h("read"), params={"limit": 201}).status_code == 422
    bad = lib.client.get("/v1/primitives", headers=lib.h("read"), params={"cursor": "bm9wZQ"})
    assert bad.status_code == 422 and bad.json()["type"].endswith("bad-cursor")


def test_patch_needs_if_match_and_applies_a_merge_patch(lib: Library) -> None:
    p = lib.primitive(tags=["a", "b"], description="old")
    url = f"/v1/primitives/{p['name']}"
    etag = lib.client.get(url, headers=lib.h()).headers["etag"]
    assert (
        lib.client.patch(url, headers=merge_patch_headers(lib, None), content=b'{"description":"new"}').status_code
        == 428
    )
    assert (
        lib.client.patch(url, headers=merge_patch_headers(lib, '"p0r0"'), content=b'{"description":"new"}').status_code
        == 412
    )
    assert lib.client.patch(url, headers=lib.h(**{"If-Match": etag}), json={"description": "new"}).status_code == 415
    r = lib.client.patch(url, headers=merge_patch_headers(lib, etag), content=b'{"description":"new","tags":null}')
    assert r.status_code == 200, r.text
    assert (r.json()["description"], r.json()["tags"]) == ("new", [])
    assert lib.client.patch(url, headers=merge_patch_headers(lib, etag), content=b'{"tags":["c"]}').status_code == 412
    immutable = lib.client.patch(
        url, headers=merge_patch_headers(lib, r.headers["etag"]), content=b'{"grasp_type":"tripod"}'
    )
    assert immutable.status_code == 422


def test_soft_delete(lib: Library) -> None:
    p = lib.primitive()
    url = f"/v1/primitives/{p['name']}"
    etag = lib.client.get(url, headers=lib.h()).headers["etag"]
    assert lib.client.delete(url, headers=lib.h()).status_code == 428
    assert lib.client.delete(url, headers=lib.h("write", **{"If-Match": etag})).status_code == 403
    assert lib.client.delete(url, headers=lib.h(**{"If-Match": etag})).status_code == 204
    assert lib.client.get(url, headers=lib.h()).status_code == 410
    names = [
        x["name"]
        for x in lib.client.get("/v1/primitives", headers=lib.h(), params={"tag": "test", "limit": 200}).json()["items"]
    ]
    assert p["name"] not in names
    assert lib.version(p["name"]).status_code == 410


# -- versions ----------------------------------------------------------------------------
def test_versions_are_numbered_hashed_and_deduplicated(lib: Library) -> None:
    name = lib.primitive()["name"]
    first = lib.version(name)
    assert first.status_code == 201
    v1 = first.json()
    assert v1["number"] == 1 and v1["parent"] is None
    assert v1["content_sha256"] == store.content_sha256(PAYLOAD)
    assert first.headers["etag"] == f'"{v1["content_sha256"]}"'
    same = lib.version(name)
    assert same.status_code == 200 and same.json()["number"] == 1
    second = lib.version(name, dmp={"weights": [1.0], "tau_s": 1.0})
    assert second.status_code == 201 and second.json()["number"] == 2 and second.json()["parent"] == 1
    latest = lib.client.get(f"/v1/primitives/{name}/versions/latest", headers=lib.h("read"))
    assert latest.json()["number"] == 2
    assert (
        lib.client.get(
            f"/v1/primitives/{name}/versions/1",
            headers=lib.h("read"),
        ).json()["payload"]
        == PAYLOAD
    )
    listed = lib.client.get(f"/v1/primitives/{name}/versions", headers=lib.h("read"), params={"limit": 1}).json()
    assert [v["number"] for v in listed["items"]] == [1] and "payload" not in listed["items"][0]
    rest = lib.client.get(
        f"/v1/primitives/{name}/versions", headers=lib.h("read"), params={"cursor": listed["next_cursor"]}
    ).json()
    assert [v["number"] for v in rest["items"]] == [2] and rest["next_cursor"] is None
    assert lib.client.get(f"/v1/primitives/{name}/versions/3", headers=lib.h("read")).status_code == 404
    assert lib.client.get(f"/v1/primitives/{name}", headers=lib.h("read")).json()["latest_version"] == 2


def test_version_payload_must_match_the_primitive(lib: Library) -> None:
    name = lib.primitive()["name"]
    tripod = lib.version(name, grasp_type="tripod", fingers=[0, 1, 2], vsg=reference_parameters("tripod").to_dict())
    assert tripod.status_code == 422 and "grasp_type, fingers differ" in tripod.json()["detail"]
    inconsistent = lib.version(name, grasp_type="tripod")
    assert inconsistent.status_code == 422 and "must match" in json.dumps(inconsistent.json()["errors"])
    not_vsg = lib.version(name, vsg={"k": [1.0]})
    assert not_vsg.status_code == 422 and "not a VSG parameter set" in json.dumps(not_vsg.json()["errors"])
    bad_parent = lib.client.post(
        f"/v1/primitives/{name}/versions",
        headers=lib.h(),
        json={"payload": PAYLOAD, "producer": "learner", "parent": 5},
    )
    assert bad_parent.status_code == 422


@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity", "1e999"])
def test_non_finite_numbers_are_rejected(lib: Library, literal: str) -> None:
    name = lib.primitive()["name"]
    body = json.dumps({"payload": PAYLOAD | {"dmp": {"k": "X"}}, "producer": "learner"}).replace('"X"', literal)
    r = lib.client.post(
        f"/v1/primitives/{name}/versions", headers=lib.h(**{"Content-Type": "application/json"}), content=body
    )
    assert r.status_code == 422, r.text
    assert r.headers["content-type"] == "application/problem+json"
    assert lib.client.get(f"/v1/primitives/{name}", headers=lib.h()).json()["latest_version"] is None


def test_size_caps(lib: Library) -> None:
    name = lib.primitive()["name"]
    long_array = lib.version(name, dmp={"k": [0.0] * 10_001})
    assert long_array.status_code == 422 and "10000" in json.dumps(long_array.json()["errors"])
    deep: Any = 0
    for _ in range(40):
        deep = [deep]
    assert lib.version(name, dmp={"deep": deep}).status_code == 422
    too_many_tags = lib.client.post(
        "/v1/primitives",
        headers=lib.h(),
        json={
            "name": "many-tags",
            "grasp_type": "pinch",
            "fingers": [0],
            "volar": False,
            "hand_model": "h",
            "tags": [f"t{i}" for i in range(33)],
        },
    )
    assert too_many_tags.status_code == 422
    huge = lib.client.post(
        f"/v1/primitives/{name}/versions",
        headers=lib.h(**{"Content-Type": "application/json"}),
        content=b'{"x":"' + b"a" * (1 << 20) + b'"}',
    )
    assert huge.status_code == 413 and huge.headers["content-type"] == "application/problem+json"
    dup = lib.client.post(
        "/v1/primitives",
        headers=lib.h(**{"Content-Type": "application/json"}),
        content=b'{"name":"a","name":"b","grasp_type":"pinch","fingers":[0],"volar":false,"hand_model":"h"}',
    )
    assert dup.status_code == 422


# -- idempotency -------------------------------------------------------------------------
def test_idempotency_key_replays_and_refuses_a_different_body(lib: Library) -> None:
    name = lib.primitive()["name"]
    url = f"/v1/primitives/{name}/versions"
    body = {"payload": PAYLOAD, "producer": "learner"}
    first = lib.client.post(url, headers=lib.h(**{"Idempotency-Key": f"k-{name}"}), json=body)
    replay = lib.client.post(url, headers=lib.h(**{"Idempotency-Key": f"k-{name}"}), json=body)
    assert (first.status_code, replay.status_code) == (201, 201)
    assert replay.json() == first.json() and replay.headers["idempotent-replayed"] == "true"
    assert replay.headers["location"] == first.headers["location"]
    other = lib.client.post(url, headers=lib.h(**{"Idempotency-Key": f"k-{name}"}), json=body | {"producer": "other"})
    assert other.status_code == 422 and other.json()["type"].endswith("idempotency-key-reused")
    versions = lib.client.get(url, headers=lib.h()).json()["items"]
    assert [v["number"] for v in versions] == [1]


def test_idempotency_key_in_flight_is_409_until_stale(lib: Library) -> None:
    name = lib.primitive()["name"]
    url = f"/v1/primitives/{name}/versions"
    body = {"payload": PAYLOAD, "producer": "learner"}
    key = f"flight-{name}"
    first = lib.client.post(url, headers=lib.h(**{"Idempotency-Key": key}), json=body)
    assert first.status_code == 201
    db: Database = lib.app.state.db
    with db.write() as session:  # put the key back into the state a request still running leaves it in
        row = session.scalar(select(IdempotencyKey).where(IdempotencyKey.key == key))
        row.state, row.response_status, row.response_body = "in_flight", None, None
    busy = lib.client.post(url, headers=lib.h(**{"Idempotency-Key": key}), json=body)
    assert busy.status_code == 409 and busy.headers["retry-after"] == "1"
    with db.write() as session:  # a request that died long ago
        row = session.scalar(select(IdempotencyKey).where(IdempotencyKey.key == key))
        row.created_at = utc_now() - dt.timedelta(minutes=5)
    retried = lib.client.post(url, headers=lib.h(**{"Idempotency-Key": key}), json=body)
    assert retried.status_code == 200 and retried.json()["number"] == 1


def test_failed_request_releases_its_idempotency_key(lib: Library) -> None:
    name = lib.primitive()["name"]
    url = f"/v1/primitives/{name}/versions"
    body = {"payload": PAYLOAD, "producer": "learner", "demonstrations": [10**9]}
    assert lib.client.post(url, headers=lib.h(**{"Idempotency-Key": f"f-{name}"}), json=body).status_code == 422
    assert lib.client.post(url, headers=lib.h(**{"Idempotency-Key": f"f-{name}"}), json=body).status_code == 422


# -- aliases -----------------------------------------------------------------------------
def test_aliases_with_history_and_if_match(lib: Library) -> None:
    name = lib.primitive()["name"]
    lib.version(name)
    lib.version(name, dmp={"weights": [2.0], "tau_s": 1.0})
    url = f"/v1/primitives/{name}/aliases/stable"
    created = lib.client.put(url, headers=lib.h("write"), json={"version": 1})
    assert created.status_code == 201 and created.json()["version"] == 1
    assert lib.client.put(url, headers=lib.h("write"), json={"version": 2}).status_code == 428
    assert lib.client.put(url, headers=lib.h("write", **{"If-Match": '"a0r0"'}), json={"version": 2}).status_code == 412
    moved = lib.client.put(url, headers=lib.h("write", **{"If-Match": created.headers["etag"]}), json={"version": 2})
    assert moved.status_code == 200 and moved.json()["version"] == 2
    assert (
        lib.client.put(
            url, headers=lib.h("write", **{"If-Match": moved.headers["etag"]}), json={"version": 3}
        ).status_code
        == 422
    )
    history = lib.client.get(f"{url}/history", headers=lib.h("read")).json()["items"]
    assert [(c["previous"], c["version"]) for c in history] == [(None, 1), (1, 2)]
    latest = lib.client.get(f"/v1/primitives/{name}/aliases/latest/history", headers=lib.h("read")).json()["items"]
    assert [(c["previous"], c["version"]) for c in latest] == [(None, 1), (1, 2)]
    aliases = lib.client.get(f"/v1/primitives/{name}/aliases", headers=lib.h("read")).json()["items"]
    assert {a["name"]: a["version"] for a in aliases} == {"latest": 2, "stable": 2}
    assert lib.client.get(f"/v1/primitives/{name}/versions/stable", headers=lib.h("read")).json()["number"] == 2
    assert lib.client.get(f"/v1/primitives/{name}/aliases/nope", headers=lib.h("read")).status_code == 404


# -- demonstrations ----------------------------------------------------------------------
def test_demonstrations_inline_and_referenced_and_linked(lib: Library) -> None:
    data = {"fingertips_m": [[0.1, 0.2, 0.3]], "run": uuid.uuid4().hex}
    inline = lib.client.post(
        "/v1/demonstrations",
        headers=lib.h("write"),
        json={"source": "online", "object_id": "cylinder_medium", "modality": "markerless_stereo", "data": data},
    )
    assert inline.status_code == 201 and inline.json()["content_sha256"] == store.content_sha256(data)
    same = lib.client.post(
        "/v1/demonstrations",
        headers=lib.h("write"),
        json={"source": "online", "object_id": "cylinder_medium", "modality": "markerless_stereo", "data": data},
    )
    assert same.status_code == 200 and same.json()["id"] == inline.json()["id"]
    digest = uuid.uuid4().hex * 2
    ref = lib.client.post(
        "/v1/demonstrations",
        headers=lib.h("write"),
        json={
            "source": "c3d",
            "object_id": "box_small",
            "modality": "mocap",
            "data_uri": "file:///data/demo1.c3d",
            "content_sha256": digest,
        },
    )
    assert ref.status_code == 201 and ref.json()["data"] is None
    for bad in ({"data_uri": "file:///x.c3d"}, {"data": data, "content_sha256": "0" * 64}, {}):
        r = lib.client.post(
            "/v1/demonstrations",
            headers=lib.h("write"),
            json={"source": "c3d", "object_id": "box_small", "modality": "mocap"} | bad,
        )
        assert r.status_code == 422, bad
    name = lib.primitive()["name"]
    ids = [inline.json()["id"], ref.json()["id"]]
    v = lib.client.post(
        f"/v1/primitives/{name}/versions",
        headers=lib.h(),
        json={"payload": PAYLOAD, "producer": "learner", "demonstrations": ids},
    )
    assert v.status_code == 201 and v.json()["demonstrations"] == sorted(ids)
    got = lib.client.get(f"/v1/demonstrations/{ids[0]}", headers=lib.h("read")).json()
    assert got["data"] == data
    listed = lib.client.get("/v1/demonstrations", headers=lib.h("read"), params={"object_id": "box_small"}).json()[
        "items"
    ]
    assert ref.json()["id"] in [d["id"] for d in listed]
    assert lib.client.get("/v1/demonstrations/999999999", headers=lib.h("read")).status_code == 404


# -- change feed -------------------------------------------------------------------------
def test_every_change_is_in_the_feed_and_published_after_commit(lib: Library) -> None:
    start = lib.client.get("/v1/events", headers=lib.h("read"), params={"after": 0, "limit": 200})
    after = start.json()["last_id"]
    while True:
        page = lib.client.get("/v1/events", headers=lib.h("read"), params={"after": after}).json()
        if not page["items"]:
            break
        after = page["last_id"]
    published_before = len(lib.sink.events)
    p = lib.primitive()
    name = p["name"]
    lib.version(name)
    lib.version(name)  # identical: no change, no event
    etag = lib.client.get(f"/v1/primitives/{name}", headers=lib.h()).headers["etag"]
    lib.client.patch(f"/v1/primitives/{name}", headers=merge_patch_headers(lib, etag), content=b'{"description":"x"}')
    lib.client.put(f"/v1/primitives/{name}/aliases/stable", headers=lib.h(), json={"version": 1})
    etag = lib.client.get(f"/v1/primitives/{name}", headers=lib.h()).headers["etag"]
    lib.client.delete(f"/v1/primitives/{name}", headers=lib.h(**{"If-Match": etag}))
    feed = lib.client.get("/v1/events", headers=lib.h("read"), params={"after": after}).json()["items"]
    assert [(e["action"], e["primitive"], e["version"]) for e in feed] == [
        ("primitive.created", name, None),
        ("version.created", name, 1),
        ("primitive.updated", name, None),
        ("alias.created", name, 1),
        ("primitive.deleted", name, None),
    ]
    assert [e["id"] for e in feed] == sorted(e["id"] for e in feed)
    assert feed[1]["after_sha256"] == store.content_sha256(PAYLOAD)
    published = lib.sink.events[published_before:]
    assert [e["id"] for e in published] == [e["id"] for e in feed]


# -- errors ------------------------------------------------------------------------------
def test_every_error_is_a_problem_document(lib: Library) -> None:
    cases = [
        lib.client.get("/no/such/route"),
        lib.client.put("/healthz"),
        lib.client.post("/v1/primitives", headers=lib.h(**{"Content-Type": "text/plain"}), content=b"hello"),
        lib.client.post("/v1/primitives", headers=lib.h(), json={"name": "x"}),
        lib.client.get("/v1/primitives/no-such-thing", headers=lib.h()),
    ]
    assert [r.status_code for r in cases] == [404, 405, 415, 422, 404]
    for r in cases:
        assert r.headers["content-type"] == "application/problem+json"
        assert {"type", "title", "status"} <= r.json().keys() and r.json()["status"] == r.status_code


def test_unexpected_errors_are_500_problems(database_url: str) -> None:
    app = create_app(LibrarySettings(database_url=database_url, auto_migrate=True))

    @app.get("/boom")
    def boom() -> None:
        raise RuntimeError("kaput")

    r = TestClient(app, raise_server_exceptions=False).get("/boom")
    assert r.status_code == 500 and r.headers["content-type"] == "application/problem+json"
    assert "kaput" not in r.text
    app.state.db.close()


def test_cors_only_when_configured(database_url: str, lib: Library) -> None:
    preflight = {"Origin": "http://viewer.example", "Access-Control-Request-Method": "GET"}
    assert "access-control-allow-origin" not in lib.client.options("/v1/primitives", headers=preflight).headers
    app = create_app(LibrarySettings(database_url=database_url, cors_origins=("http://viewer.example",)))
    r = TestClient(app).options("/v1/primitives", headers=preflight)
    assert r.headers["access-control-allow-origin"] == "http://viewer.example"
    app.state.db.close()


def test_health_and_readiness(lib: Library) -> None:
    assert lib.client.get("/healthz").json() == {"status": "ok"}
    ready = lib.client.get("/readyz").json()
    assert ready["status"] == "ready" and ready["migration"] == lib.app.state.db.head_revision()


def test_refuses_an_unmigrated_database(tmp_path: Path) -> None:
    with pytest.raises(NotMigratedError, match="graspcycle library migrate"):
        create_app(LibrarySettings(data_dir=tmp_path))


def test_openapi_documents_every_operation(lib: Library) -> None:
    spec = lib.client.get("/openapi.json").json()
    operations = [op for path in spec["paths"].values() for op in path.values()]
    ids = [op["operationId"] for op in operations]
    assert len(ids) == len(set(ids)) == 18
    for op in operations:
        assert "500" in op["responses"], op["operationId"]
        if op["operationId"] not in {"health", "ready"}:
            assert {"401", "403", "422"} <= op["responses"].keys(), op["operationId"]
            assert op["security"] == [{"HTTPBearer": []}]
        for status, response in op["responses"].items():
            if status.startswith(("4", "5")):
                assert list(response["content"]) == ["application/problem+json"], (op["operationId"], status)


# -- tokens ------------------------------------------------------------------------------
def test_token_cli_create_list_revoke(database_url: str, lib: Library) -> None:
    runner = CliRunner()
    env = {"GC_LIBRARY_DATABASE_URL": database_url}
    name = f"executor-{uuid.uuid4().hex[:6]}"
    created = runner.invoke(cli.app, ["token", "create", name, "--scope", "read"], env=env)
    assert created.exit_code == 0, created.output
    token = created.output.strip()
    assert lib.client.get("/v1/primitives", headers={"Authorization": f"Bearer {token}"}).status_code == 200
    assert lib.client.post("/v1/primitives", headers={"Authorization": f"Bearer {token}"}, json={}).status_code == 403
    listed = runner.invoke(cli.app, ["token", "list"], env=env)
    assert name in listed.output and token.split("_", 2)[2] not in listed.output
    assert runner.invoke(cli.app, ["token", "revoke", name], env=env).exit_code == 0
    # revocation holds from the next request on (no cache), though the CLI wrote from outside the app
    assert lib.client.get("/v1/primitives", headers={"Authorization": f"Bearer {token}"}).status_code == 401
    assert runner.invoke(cli.app, ["token", "create", "x", "--scope", "root"], env=env).exit_code == 2


def test_expired_and_malformed_tokens_are_refused(lib: Library) -> None:
    with lib.app.state.db.write() as session:
        _row, token = create_token(
            session, f"old-{uuid.uuid4().hex[:6]}", ["admin"], expires_at=utc_now() - dt.timedelta(seconds=1)
        )
    for bad in (token, "gc_nope_" + "x" * 20, "garbage", lib.tokens["admin"][:-1] + "?"):
        r = lib.client.get("/v1/primitives", headers={"Authorization": f"Bearer {bad}"})
        assert r.status_code == 401 and r.headers["www-authenticate"].startswith('Bearer realm="graspcycle-library"')


def test_a_body_route_without_a_body_answers_at_once(lib: Library) -> None:
    name = lib.primitive()["name"]
    r = lib.client.post(f"/v1/primitives/{name}/versions", headers=lib.h(), timeout=5)
    assert r.status_code == 422 and r.headers["content-type"] == "application/problem+json"


def test_sqlite_connections_are_durable_and_strict(tmp_path: Path) -> None:
    db = Database(sqlite_url(tmp_path))
    with db.engine.connect() as conn:
        pragmas = {
            p: conn.exec_driver_sql(f"PRAGMA {p}").scalar()
            for p in ("journal_mode", "synchronous", "foreign_keys", "busy_timeout")
        }
    assert pragmas == {"journal_mode": "wal", "synchronous": 2, "foreign_keys": 1, "busy_timeout": 30_000}
    db.close()


def test_the_service_refuses_an_unmigrated_database(tmp_path: Path) -> None:
    env = dict(os.environ, GC_DATA_DIR=str(tmp_path), GC_ROUTER="tcp/127.0.0.1:1")
    env.pop("GC_LIBRARY_AUTO_MIGRATE", None)
    result = subprocess.run(
        [sys.executable, "-m", "services.library"],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
        cwd=Path(__file__).resolve().parents[1],
    )
    assert result.returncode == 2
    assert "graspcycle library migrate" in result.stderr
