"""Schemathesis against the library's own OpenAPI document (stateless and stateful), with a valid token."""

from __future__ import annotations

import tempfile
from pathlib import Path

import schemathesis
from hypothesis import HealthCheck, settings

from services.library.app import create_app
from services.library.settings import LibrarySettings
from services.library.testing import new_token

TOKEN = new_token()
DATA_DIR = Path(tempfile.mkdtemp(prefix="gc-schemathesis-"))
app = create_app(LibrarySettings(data_dir=DATA_DIR, auto_migrate=True, bootstrap_token=TOKEN))
AUTH = {"Authorization": f"Bearer {TOKEN}"}
# Schema-valid requests may still be refused for reasons a schema cannot state: a deleted
# primitive (410), a stale If-Match (412), a payload that does not match its primitive or a
# cursor this API never gave out (422), a missing If-Match (428).
CONFIG = schemathesis.config.SchemathesisConfig.from_str(f"""
[auth.openapi.HTTPBearer]
bearer = "{TOKEN}"

[checks.positive_data_acceptance]
expected-statuses = ["2xx", "3xx", "401", "403", "404", "409", "410", "412", "422", "428", "429"]
""")
schema = schemathesis.openapi.from_asgi("/openapi.json", app, config=CONFIG)
FAST = settings(max_examples=15, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)


@schema.parametrize()
@FAST
def test_stateless(case: schemathesis.Case) -> None:
    case.call_and_validate()


TestStateful = schema.as_state_machine().TestCase
TestStateful.settings = settings(
    max_examples=15, stateful_step_count=8, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True
)
