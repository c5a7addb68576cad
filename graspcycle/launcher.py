"""``graspcycle up``: an in-process zenoh router and every service as a child process.

Each service runs as ``python -m services.<name>`` (or any dotted module given in
``--services``), its output streamed with a ``[name]`` prefix. Ctrl-C (SIGINT) or
SIGTERM stops every child (SIGINT, then SIGKILL after a grace period) and the router.
A child that dies is reported with its exit status and the last lines it logged, and
restarted with exponential backoff unless restarts are off.
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import uuid
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from proto import bus, keys

STOP_GRACE_S = 5.0
LOG_TAIL_LINES = 20
VIEWER_MODES = ("spawn", "web", "save", "none")
RERUN_GRPC_PORT = 9876
RERUN_WEB_PORT = 9090
VIEWER_START_S = 15.0
RESTART_BACKOFF_S = 1.0
RESTART_BACKOFF_MAX_S = 30.0
RESTART_RESET_S = 60.0


def service_module(name: str) -> str:
    """The module a service runs as: ``services.<name>``, or a dotted module path as given."""
    return name if "." in name else f"services.{name}"


def service_exists(name: str) -> bool:
    """True if ``python -m <module>`` can run (a package with ``__main__`` or a module)."""
    module = service_module(name)
    try:
        spec = importlib.util.find_spec(module)
        if spec is None:
            return False
        if spec.submodule_search_locations is not None:
            return importlib.util.find_spec(f"{module}.__main__") is not None
        return True
    except (ImportError, ValueError):
        return False


def service_command(name: str) -> list[str]:
    """The command line of one service, as ``graspcycle up`` and docker compose run it."""
    return ["python", "-m", service_module(name)]


STACK_TOKEN_FILE = "stack-token"
LIBRARY_URL = "http://127.0.0.1:8000"


def stack_token(data_dir: Path, create: bool = False) -> str:
    """The library token of a local stack, kept in ``DATA_DIR/stack-token`` (mode 0600).

    ``graspcycle up`` creates it on first start and hands it to the library as its
    bootstrap token (admin scope) and to the learner and executor as their bearer token,
    so a fresh data folder works without setup and restarts keep the same token. Returns
    "" if there is none and ``create`` is False.
    """
    path = data_dir / STACK_TOKEN_FILE
    if path.exists():
        return path.read_text().strip()
    if not create:
        return ""
    data_dir.mkdir(parents=True, exist_ok=True)
    token = f"gc_{secrets.token_hex(6)}_{secrets.token_urlsafe(32)}"
    descriptor = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(descriptor, "w") as file:
        file.write(token + "\n")
    return token


def read_credentials(path: Path) -> bus.Credentials:
    """The stack's own zenoh user: the first ``user:password`` line of the router's credentials file."""
    for line in path.read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            user, sep, password = line.strip().partition(":")
            if sep and user and password:
                return bus.Credentials(user, password)
    raise ValueError(f"{path}: no 'user:password' line")


@dataclass
class Child:
    name: str
    process: subprocess.Popen
    started_at: float = 0.0
    tail: deque = field(default_factory=lambda: deque(maxlen=LOG_TAIL_LINES))
    reported: bool = False
    restarts: int = 0
    restart_at: float | None = None


@dataclass(frozen=True)
class Viewer:
    """The stack's Rerun viewer (``--viewer``, ``--save``, ``--viewer-port``): the one place for its options.

    ``spawn`` opens a native viewer, ``web`` serves the web viewer on ``web_port``, ``save``
    runs a headless gRPC server that writes everything the services log (and the blueprint) to
    ``save_path``, ``none`` turns dashboards off. The services reach the viewer at :attr:`url`.
    """

    mode: str = "none"
    save_path: Path | None = None
    grpc_port: int = RERUN_GRPC_PORT
    web_port: int = RERUN_WEB_PORT

    def __post_init__(self) -> None:
        if self.mode not in VIEWER_MODES:
            raise ValueError(f"viewer must be one of {', '.join(VIEWER_MODES)}, got {self.mode!r}")
        if self.mode == "save" and self.save_path is None:
            raise ValueError("--viewer save needs --save FILE.rrd")

    @property
    def url(self) -> str:
        """What the services get as ``GC_RERUN``: the viewer's gRPC URL, or ``none``."""
        return "none" if self.mode == "none" else f"rerun+http://127.0.0.1:{self.grpc_port}/proxy"

    def command(self) -> list[str] | None:
        """The ``rerun`` process of this mode; ``None`` for ``none``."""
        if self.mode == "none":
            return None
        rerun = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
        local = [rerun, "--bind", "127.0.0.1", "--port", str(self.grpc_port)]  # the stack is local
        return {
            "spawn": local,
            "web": [*local, "--serve-web", "--web-viewer-port", str(self.web_port)],
            "save": [*local, "--serve-grpc", "--save", str(self.save_path)],
        }[self.mode]

    def where(self) -> str:
        """Where the recording can be seen, for reports."""
        return {
            "web": f"http://127.0.0.1:{self.web_port}",
            "save": str(self.save_path),
            "spawn": "the native Rerun viewer",
            "none": "none (--viewer none)",
        }[self.mode]


def wait_for_port(port: int, timeout_s: float) -> bool:
    """True once something accepts TCP connections on 127.0.0.1:``port``."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        with contextlib.suppress(OSError), socket.create_connection(("127.0.0.1", port), timeout=0.5):
            return True
        time.sleep(0.1)
    return False


class Stack:
    """The running stack: router, viewer and service children."""

    def __init__(
        self,
        services: Sequence[str],
        robot: str = keys.DEFAULT_ROBOT,
        data_dir: Path = Path("data"),
        router: str | None = None,
        listen: str = bus.DEFAULT_ENDPOINT,
        viewer: Viewer = Viewer(),
        restart: bool = True,
        zenoh_credentials: Path | None = None,
        env: dict[str, str] | None = None,
        echo: Callable[[str], None] = print,
    ):
        keys.robot_prefix(robot)
        self.services = list(services)
        self.robot = robot
        self.data_dir = data_dir
        self.external_router = router
        self.endpoint = router or listen
        self.viewer = viewer
        self.restart = restart
        self.zenoh_credentials = zenoh_credentials
        self.credentials = read_credentials(zenoh_credentials) if zenoh_credentials else None
        self.recording_id = str(uuid.uuid4())
        self.extra_env = env or {}
        self.echo = echo
        self.router: bus.Router | None = None
        self.viewer_process: subprocess.Popen | None = None
        self.children: dict[str, Child] = {}
        self._echo_lock = threading.Lock()

    def child_env(self) -> dict[str, str]:
        env = dict(os.environ)
        env.update(
            GC_ROBOT=self.robot,
            GC_ROUTER=self.endpoint,
            GC_DATA_DIR=str(self.data_dir),
            GC_RECORDING_ID=self.recording_id,
            GC_RERUN=self.viewer.url,
            PYTHONUNBUFFERED="1",
        )
        env.setdefault("MUJOCO_GL", "egl")
        token = os.environ.get("GC_LIBRARY_TOKEN") or stack_token(self.data_dir, create=True)
        env.setdefault("GC_LIBRARY_URL", LIBRARY_URL)
        env.update(GC_LIBRARY_TOKEN=token, GC_LIBRARY_BOOTSTRAP_TOKEN=token)
        env.setdefault("GC_LIBRARY_AUTO_MIGRATE", "1")
        if self.credentials is not None:
            env.update(GC_ZENOH_USER=self.credentials.user, GC_ZENOH_PASSWORD=self.credentials.password)
        env.update(self.extra_env)
        return env

    def _say(self, line: str) -> None:
        with self._echo_lock:
            self.echo(line)

    def start(self) -> list[str]:
        """Start router, viewer and the services that exist; return the names started."""
        self.data_dir.mkdir(parents=True, exist_ok=True)
        if self.external_router is None:
            credentials_file = str(self.zenoh_credentials) if self.zenoh_credentials else None
            self.router = bus.Router([self.endpoint], credentials_file=credentials_file).start()
            self._say(f"[graspcycle] zenoh router listening on {self.endpoint}")
        else:
            self._say(f"[graspcycle] using the zenoh router at {self.endpoint}")
        if "library" in self.services:
            self._say(
                f"[graspcycle] library at {self.child_env()['GC_LIBRARY_URL']}/v1, token in {self.data_dir / STACK_TOKEN_FILE} "
                f"(curl -H \"Authorization: Bearer $(cat {self.data_dir / STACK_TOKEN_FILE})\" ...)"
            )
        command = self.viewer.command()
        if command is not None:
            # Its own session: Ctrl-C in the terminal reaches the services, and `stop` ends the viewer
            # only after them, so everything they logged on the way out is in (and in the .rrd).
            self.viewer_process = subprocess.Popen(
                command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
            )
            if wait_for_port(self.viewer.grpc_port, VIEWER_START_S):
                from services.dashboard import send_blueprint  # rerun only loads when a viewer runs

                send_blueprint(self.viewer.url, self.recording_id)
                self._say(f"[graspcycle] Rerun viewer ({self.viewer.mode}): {self.viewer.where()}, blueprint sent")
            else:
                self._say(f"[graspcycle] Rerun viewer ({self.viewer.mode}) did not listen on port "
                          f"{self.viewer.grpc_port} within {VIEWER_START_S:.0f} s: dashboards may be lost")
        started = []
        for name in self.services:
            if not service_exists(name):
                self._say(f"[graspcycle] service {name!r} does not exist yet ({service_module(name)}): skipped")
                continue
            self.children[name] = self._spawn(name)
            started.append(name)
        return started

    def _spawn(self, name: str) -> Child:
        process = subprocess.Popen(
            [sys.executable, *service_command(name)[1:]],
            env=self.child_env(),
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            text=True,
            bufsize=1,
        )
        child = Child(name, process, started_at=time.monotonic())
        threading.Thread(target=self._stream, args=(child,), daemon=True).start()
        self._say(f"[graspcycle] started {name} (pid {process.pid})")
        return child

    def _stream(self, child: Child) -> None:
        assert child.process.stdout is not None
        for line in child.process.stdout:
            line = line.rstrip("\n")
            child.tail.append(line)
            self._say(f"[{child.name}] {line}")

    def supervise(self) -> bool:
        """Report children that died and restart them with exponential backoff.

        A child is restarted after ``RESTART_BACKOFF_S * 2**n`` seconds (at most
        ``RESTART_BACKOFF_MAX_S``), n counting its restarts since it last stayed up for
        ``RESTART_RESET_S``. Returns True if any child died since the last call.
        """
        died = False
        now = time.monotonic()
        for name, child in list(self.children.items()):
            if child.process.poll() is None:
                continue
            if not child.reported:
                child.reported = True
                died = True
                self.report_dead(child)
                if not self.restart:
                    continue
                if now - child.started_at > RESTART_RESET_S:
                    child.restarts = 0
                delay = min(RESTART_BACKOFF_S * 2**child.restarts, RESTART_BACKOFF_MAX_S)
                child.restart_at = now + delay
                self._say(f"[graspcycle] restarting {name} in {delay:.1f} s (restart {child.restarts + 1})")
            elif child.restart_at is not None and now >= child.restart_at:
                replacement = self._spawn(name)
                replacement.restarts = child.restarts + 1
                self.children[name] = replacement
        return died

    def report_dead(self, child: Child) -> None:
        code = child.process.returncode
        how = f"signal {signal.Signals(-code).name}" if code < 0 else f"exit status {code}"
        self._say(f"[graspcycle] service {child.name} died ({how}); its last lines:")
        for line in list(child.tail)[-10:]:
            self._say(f"[graspcycle]   | {line}")

    def stop(self) -> None:
        """SIGINT every child, SIGKILL what is left after the grace period, stop router and viewer."""
        running = [c for c in self.children.values() if c.process.poll() is None]
        for child in running:
            child.process.send_signal(signal.SIGINT)
        deadline = time.monotonic() + STOP_GRACE_S
        for child in running:
            try:
                child.process.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                self._say(f"[graspcycle] {child.name} did not stop within {STOP_GRACE_S} s: killed")
                child.process.kill()
                child.process.wait()
        if self.viewer_process is not None and self.viewer_process.poll() is None:
            self.viewer_process.send_signal(signal.SIGINT)  # after the services: all they logged is in
            try:
                self.viewer_process.wait(timeout=STOP_GRACE_S)
            except subprocess.TimeoutExpired:
                self.viewer_process.kill()
        if self.router is not None:
            self.router.stop()
        self._say("[graspcycle] stopped")


def run_stack(stack: Stack) -> int:
    """Supervise until SIGINT/SIGTERM; return 0 on a clean stop, 1 if a service ever died."""
    stop = threading.Event()
    previous = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    died = False
    try:
        stack.start()
        if not stack.children:
            stack._say("[graspcycle] no services running; the router stays up until Ctrl-C")
        while not stop.wait(0.2):
            died = stack.supervise() or died
    finally:
        stack.stop()
        for s, handler in previous.items():
            signal.signal(s, handler)
    return 1 if died else 0
