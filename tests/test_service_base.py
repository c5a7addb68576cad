"""The shared service runner: configuration from flags and GC_* variables, status counters."""

from __future__ import annotations

import time

import pytest

from proto import ServiceStatus, bus, keys
from services.base import Service, parse_config, warm_up_in_background
from tests.support.net import free_endpoint


def test_config_from_environment_and_flags(monkeypatch, tmp_path):
    monkeypatch.setenv("GC_ROBOT", "armar3a")
    monkeypatch.setenv("GC_ROUTER", "tcp/10.0.0.1:7447, tcp/10.0.0.2:7447")
    monkeypatch.setenv("GC_DATA_DIR", str(tmp_path))
    config = parse_config("learner", [])
    assert config.robot == "armar3a"
    assert config.router == ["tcp/10.0.0.1:7447", "tcp/10.0.0.2:7447"]
    assert config.data_dir == tmp_path
    config = parse_config("learner", ["--robot", "armar3b", "--router", "tcp/127.0.0.1:1"])
    assert config.robot == "armar3b" and config.router == ["tcp/127.0.0.1:1"]


def test_service_specific_flags_land_in_extra():
    config = parse_config("x", ["--rate", "5"], add_arguments=lambda p: p.add_argument("--rate", type=float))
    assert config.extra.rate == 5.0


def test_bad_robot_name_is_refused():
    with pytest.raises(ValueError, match="robot name"):
        parse_config("x", ["--robot", "Not Valid"])


def test_service_publishes_liveliness_and_health_counters():
    endpoint = free_endpoint()
    with bus.Router([endpoint]):
        service = Service(parse_config("probe", ["--router", endpoint]))
        observer = bus.open_session([endpoint])
        try:
            statuses = []
            bus.subscribe(observer, keys.status("probe"), ServiceStatus, lambda m, k: statuses.append(m))
            assert "probe" in bus.wait_alive(observer, keys.alive_all(), ["probe"], timeout_s=10)
            service.counters.add("messages_in", 3)
            deadline = time.monotonic() + 5
            while time.monotonic() < deadline and not any(s.messages_in == 3 for s in statuses):
                time.sleep(0.05)
            assert any(s.service == "probe" and s.messages_in == 3 for s in statuses)
        finally:
            service.close()
            observer.close()


def test_warm_up_runs_in_the_background_and_a_failure_is_only_logged(caplog):
    endpoint = free_endpoint()
    with bus.Router([endpoint]):
        service = Service(parse_config("probe", ["--router", endpoint]))
        try:
            with caplog.at_level("INFO"):
                warm_up_in_background(service, "the solver", lambda: 1.25).join(5.0)

                def broken() -> float:
                    raise RuntimeError("no compiler")

                thread = warm_up_in_background(service, "the other solver", broken)
                thread.join(5.0)
            assert not thread.is_alive()
            assert "the solver warmed up in 1.2 s" in caplog.text
            assert "warming up the other solver failed" in caplog.text and "no compiler" in caplog.text
        finally:
            service.close()


def test_status_says_ready_only_once_every_warm_up_has_finished():
    import threading

    endpoint = free_endpoint()
    release = threading.Event()
    with bus.Router([endpoint]):
        service = Service(parse_config("probe", ["--router", endpoint]), warming=["the solver"])
        observer = bus.open_session([endpoint])
        try:
            statuses: list[ServiceStatus] = []
            bus.subscribe(observer, keys.status("probe"), ServiceStatus, lambda m, k: statuses.append(m))
            thread = warm_up_in_background(service, "the solver", lambda: float(release.wait(10.0)))
            deadline = time.monotonic() + 5
            while time.monotonic() < deadline and not statuses:
                time.sleep(0.05)
            assert statuses and not statuses[-1].ready
            assert statuses[-1].detail["warming"] == ["the solver"]
            release.set()
            thread.join(5.0)
            seen = len(statuses)
            deadline = time.monotonic() + 5
            while time.monotonic() < deadline and len(statuses) == seen:
                time.sleep(0.05)
            assert statuses[-1].ready and statuses[-1].detail["warming"] == []
        finally:
            service.close()
            observer.close()


def test_a_failed_warm_up_still_makes_the_service_ready():
    endpoint = free_endpoint()
    with bus.Router([endpoint]):
        service = Service(parse_config("probe", ["--router", endpoint]))
        try:
            def broken() -> float:
                raise RuntimeError("no compiler")

            warm_up_in_background(service, "the solver", broken).join(5.0)
            assert service.status().ready
        finally:
            service.close()


def test_the_warm_ups_learn_and_integrate_once():
    from grasp import learn, reproduce

    assert 0.0 < reproduce.warm_up() < 120.0
    assert 0.0 < learn.warm_up() < 300.0
