"""A real library server publishes a LibraryEvent on gc/library/events for each committed change."""

from __future__ import annotations

import threading
import time
import uuid
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from grasp.taxonomy import reference_parameters
from proto import LibraryEvent, bus, keys
from services.library.testing import LibraryServer

PAYLOAD = {
    "grasp_type": "circular_disk",
    "fingers": [0, 1, 2, 3, 4],
    "volar": False,
    "hand_model": "armar3b_hand",
    "vsg": reference_parameters("circular_disk").to_dict(),
    "dmp": {"w": [0.5]},
}


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LibraryServer]:
    with LibraryServer(Path(tmp_path_factory.mktemp("events"))) as running:
        yield running


class Listener:
    def __init__(self, endpoint: str) -> None:
        self.session = bus.open_session([endpoint])
        self.events: list[LibraryEvent] = []
        self.lock = threading.Lock()
        self.subscriber = bus.subscribe(self.session, keys.library_events(), LibraryEvent, self.on_event)

    def on_event(self, event: LibraryEvent, _key: str) -> None:
        with self.lock:
            self.events.append(event)

    def wait_for(self, count: int, timeout_s: float = 10.0) -> list[LibraryEvent]:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self.lock:
                if len(self.events) >= count:
                    return list(self.events)
            time.sleep(0.02)
        return list(self.events)

    def close(self) -> None:
        self.subscriber.undeclare()
        self.session.close()


def new_primitive(client: httpx.Client) -> str:
    name = f"disk-{uuid.uuid4().hex[:8]}"
    r = client.post(
        "/v1/primitives",
        json={k: PAYLOAD[k] for k in ("grasp_type", "fingers", "volar", "hand_model")} | {"name": name},
    )
    assert r.status_code == 201
    return name


def test_each_change_publishes_an_event_with_its_audit_id(server: LibraryServer) -> None:
    listener = Listener(server.router_endpoint)
    try:
        with httpx.Client(base_url=server.url, headers=server.headers) as client:
            deadline = time.monotonic() + 10
            while not listener.events and time.monotonic() < deadline:  # until the subscription is routed
                new_primitive(client)
                time.sleep(0.1)
            warm = listener.wait_for(1)
            assert warm, "no LibraryEvent arrived"
            after = max(e.audit_id for e in warm)
            time.sleep(0.3)
            with listener.lock:
                listener.events.clear()
            name = new_primitive(client)
            version = client.post(
                f"/v1/primitives/{name}/versions", json={"payload": PAYLOAD, "producer": "learner"}
            ).json()
            etag = client.get(f"/v1/primitives/{name}").headers["etag"]
            client.patch(
                f"/v1/primitives/{name}",
                content=b'{"tags":["events"]}',
                headers={"If-Match": etag, "Content-Type": "application/merge-patch+json"},
            ).raise_for_status()
            client.put(f"/v1/primitives/{name}/aliases/stable", json={"version": 1}).raise_for_status()
            demo = client.post(
                "/v1/demonstrations",
                json={
                    "source": "online",
                    "object_id": "disc_medium",
                    "modality": "markerless_stereo",
                    "data": {"run": name},
                },
            )
            assert demo.status_code == 201
            etag = client.get(f"/v1/primitives/{name}").headers["etag"]
            client.delete(f"/v1/primitives/{name}", headers={"If-Match": etag}).raise_for_status()
            feed = client.get("/v1/events", params={"after": after}).json()["items"]
        got = listener.wait_for(len(feed))
    finally:
        listener.close()
    mine = [e for e in got if e.audit_id > after]
    assert [e.audit_id for e in sorted(mine, key=lambda e: e.audit_id)] == [e["id"] for e in feed]
    ours = [
        (e.target, e.action, e.primitive, e.version, e.alias)
        for e in sorted(mine, key=lambda e: e.audit_id)
        if e.primitive == name or e.target == "demonstration"
    ]
    assert ours == [
        ("primitive", "created", name, 0, ""),
        ("version", "created", name, 1, ""),
        ("primitive", "updated", name, 0, ""),
        ("alias", "created", name, 1, "stable"),
        ("demonstration", "created", "", 0, ""),
        ("primitive", "deleted", name, 0, ""),
    ]
    version_event = next(e for e in mine if e.target == "version")
    assert version_event.etag == f'"{version["content_sha256"]}"'


def test_a_late_subscriber_catches_up_from_the_feed(server: LibraryServer) -> None:
    with httpx.Client(base_url=server.url, headers=server.headers) as client:
        missed = [new_primitive(client) for _ in range(3)]
        last_seen = client.get("/v1/events", params={"after": 0}).json()
        while last_seen["items"] and len(last_seen["items"]) == 200:
            last_seen = client.get("/v1/events", params={"after": last_seen["last_id"]}).json()
        catch_up = client.get("/v1/events", params={"after": last_seen["last_id"] - 3}).json()["items"]
    assert [e["primitive"] for e in catch_up] == missed
