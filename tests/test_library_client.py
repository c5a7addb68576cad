"""services.library.client against the real app (in process): retries, caching, aliases, feed."""

from __future__ import annotations

import uuid
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from fastapi.testclient import TestClient

from grasp.taxonomy import reference_parameters
from services.library.app import create_app
from services.library.client import LibraryClient, LibraryError
from services.library.settings import LibrarySettings
from services.library.testing import new_token

PAYLOAD = {
    "grasp_type": "spherical_precision",
    "fingers": [0, 1, 2, 3, 4],
    "volar": False,
    "hand_model": "armar3b_hand",
    "vsg": reference_parameters("spherical_precision").to_dict(),
    "dmp": {"w": [0.25]},
}


class LoseFirstResponse(httpx.BaseTransport):
    """Delivers the first request but loses its response, as a dropped connection would."""

    def __init__(self, inner: httpx.BaseTransport) -> None:
        self.inner, self.lost, self.statuses = inner, False, []

    def handle_request(self, request: httpx.Request) -> httpx.Response:
        response = self.inner.handle_request(request)
        self.statuses.append(response.status_code)
        if not self.lost and request.method == "POST":
            self.lost = True
            response.read()
            raise httpx.ReadError("connection reset", request=request)
        return response


@pytest.fixture(scope="module")
def app_and_token(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[TestClient, str]]:
    token = new_token()
    app = create_app(
        LibrarySettings(data_dir=Path(tmp_path_factory.mktemp("client")), auto_migrate=True, bootstrap_token=token)
    )
    yield TestClient(app), token
    app.state.db.close()


def client_for(app_and_token: tuple[TestClient, str], transport: httpx.BaseTransport | None = None) -> LibraryClient:
    test_client, token = app_and_token
    http = httpx.Client(base_url="http://testserver", transport=transport or test_client._transport)
    return LibraryClient(token=token, http=http)


def new_primitive(client: LibraryClient) -> str:
    name = f"sphere-{uuid.uuid4().hex[:8]}"
    client.ensure_primitive(name, "spherical_precision", [0, 1, 2, 3, 4], False, "armar3b_hand", tags=["client"])
    return name


def test_a_lost_response_is_retried_with_the_same_key_and_stored_once(app_and_token: tuple[TestClient, str]) -> None:
    name = new_primitive(client_for(app_and_token))
    lossy = LoseFirstResponse(app_and_token[0]._transport)
    client = client_for(app_and_token, lossy)
    version = client.create_version(name, PAYLOAD, "learner", metrics={"residual": 0.01})
    assert version["number"] == 1 and lossy.statuses == [201, 201]
    assert [v["number"] for v in client.list_versions(name)] == [1]


def test_ensure_primitive_and_versions_and_cache(app_and_token: tuple[TestClient, str]) -> None:
    client = client_for(app_and_token)
    name = new_primitive(client)
    assert client.ensure_primitive(name, "spherical_precision", [0, 1, 2, 3, 4], False, "armar3b_hand")["name"] == name
    first = client.create_version(name, PAYLOAD, "learner")
    again = client.create_version(name, PAYLOAD, "learner")
    assert first["number"] == again["number"] == 1
    seen: list[int] = []
    client.http.event_hooks["response"] = [lambda r: seen.append(r.status_code)]
    assert client.get_version(name)["payload"] == PAYLOAD
    assert client.get_version(name)["number"] == 1
    assert seen == [200, 304]
    second = client.create_version(name, PAYLOAD | {"dmp": {"w": [0.5]}}, "learner")
    assert client.get_version(name)["number"] == second["number"] == 2


def test_aliases_patch_listing_and_feed(app_and_token: tuple[TestClient, str]) -> None:
    client = client_for(app_and_token)
    _, start = client.events()
    name = new_primitive(client)
    client.create_version(name, PAYLOAD, "learner")
    client.create_version(name, PAYLOAD | {"dmp": {"w": [4.0]}}, "learner")
    assert client.set_alias(name, "stable", 1)["version"] == 1
    assert client.set_alias(name, "stable", 2)["version"] == 2
    assert client.get_version(name, "stable")["number"] == 2
    assert client.update_primitive(name, {"description": "ball grasp"})["description"] == "ball grasp"
    assert name in [p["name"] for p in client.list_primitives(tags=["client"], page_size=1)]
    demo = client.create_demonstration("online", "sphere_medium", "markerless_stereo", data={"n": name})
    assert demo["id"] >= 1
    items, last = client.events(after=start)
    assert [e["action"] for e in items if e["primitive"] == name] == [
        "primitive.created",
        "version.created",
        "version.created",
        "alias.created",
        "alias.updated",
        "primitive.updated",
    ]
    assert last == items[-1]["id"]
    with pytest.raises(LibraryError) as missing:
        client.get_primitive("no-such-primitive")
    assert missing.value.status == 404 and missing.value.problem["status"] == 404
