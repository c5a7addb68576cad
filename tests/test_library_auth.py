"""Every route but the health checks demands a token with the right scope (walks the route table)."""

from __future__ import annotations

import re
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from services.library.app import create_app
from services.library.auth import create_token
from services.library.problems import api_routes
from services.library.settings import LibrarySettings
from services.library.testing import new_token

PUBLIC = {"/healthz", "/readyz", "/openapi.json", "/docs", "/docs/oauth2-redirect"}
"""Open on purpose: health checks, and the API description (see services/library/README.md, Tokens)."""
SCOPE_OF = {"GET": "read", "POST": "write", "PUT": "write", "PATCH": "write", "DELETE": "admin"}
ORDER = ("read", "write", "admin")


@pytest.fixture(scope="module")
def client_and_tokens(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[TestClient, dict[str, str]]]:
    boot = new_token()
    app = create_app(
        LibrarySettings(data_dir=Path(tmp_path_factory.mktemp("auth")), auto_migrate=True, bootstrap_token=boot)
    )
    tokens = {"admin": boot}
    with app.state.db.write() as session:
        for scope in ("read", "write"):
            tokens[scope] = create_token(session, f"{scope}-{uuid.uuid4().hex[:6]}", [scope])[1]
    yield TestClient(app, raise_server_exceptions=False), tokens
    app.state.db.close()


def concrete(path: str) -> str:
    return re.sub(r"\{(\w+)\}", lambda m: "7" if m.group(1) in {"demo_id", "ref"} else "some-name", path)


def routes(client: TestClient) -> list[tuple[str, str]]:
    found = [(method, route.path) for route in api_routes(client.app.routes) for method in sorted(route.methods)]
    assert len(found) >= 18
    return found


def test_every_route_but_health_needs_a_token(client_and_tokens: tuple[TestClient, dict[str, str]]) -> None:
    client, _ = client_and_tokens
    for method, path in routes(client):
        response = client.request(method, concrete(path), json={})
        if path in PUBLIC:
            assert response.status_code == 200, (method, path)
            continue
        assert response.status_code == 401, (method, path, response.status_code)
        assert response.headers["www-authenticate"].startswith("Bearer"), (method, path)
        assert response.headers["content-type"] == "application/problem+json"
        wrong = client.request(method, concrete(path), json={}, headers={"Authorization": "Bearer " + new_token()})
        assert wrong.status_code == 401 and 'error="invalid_token"' in wrong.headers["www-authenticate"]


def test_every_route_checks_its_scope(client_and_tokens: tuple[TestClient, dict[str, str]]) -> None:
    client, tokens = client_and_tokens
    for method, path in routes(client):
        if path in PUBLIC:
            continue
        needed = SCOPE_OF[method]
        for scope in ORDER:
            response = client.request(
                method, concrete(path), json={}, headers={"Authorization": f"Bearer {tokens[scope]}"}
            )
            if ORDER.index(scope) < ORDER.index(needed):
                assert response.status_code == 403, (method, path, scope)
                assert f'scope="{needed}"' in response.headers["www-authenticate"]
            else:
                assert response.status_code not in (401, 403), (method, path, scope, response.text)


def test_the_public_api_description_carries_no_stored_data(
    client_and_tokens: tuple[TestClient, dict[str, str]],
) -> None:
    client, tokens = client_and_tokens
    name = f"private-{uuid.uuid4().hex[:8]}"
    created = client.post(
        "/v1/primitives",
        json={"name": name, "grasp_type": "tripod", "fingers": [0, 1, 2], "volar": False, "hand_model": "h"},
        headers={"Authorization": f"Bearer {tokens['write']}"},
    )
    assert created.status_code == 201
    for path in ("/openapi.json", "/docs"):
        response = client.get(path)
        assert response.status_code == 200
        assert name not in response.text and tokens["admin"].split("_")[1] not in response.text
