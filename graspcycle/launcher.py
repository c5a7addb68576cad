"""``graspcycle up``: an in-process zenoh router and every service as a child process.

Each service runs as ``python -m services.<name>`` (or any dotted module given in
``--services``), its output streamed with a ``[name]`` prefix. Ctrl-C (SIGINT) or
SIGTERM stops every child (SIGINT, then SIGKILL after a grace period) and the router.
A child that dies is reported with its exit status and the last lines it logged.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import signal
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


@dataclass
class Child:
    name: str
    process: subprocess.Popen
    tail: deque = field(default_factory=lambda: deque(maxlen=LOG_TAIL_LINES))
    reported: bool = False


def rerun_viewer_command(mode: str, save_path: Path | None) -> list[str] | None:
    """The ``rerun`` process for a viewer mode; ``None`` for ``none``."""
    rerun = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    port = str(RERUN_GRPC_PORT)
    if mode == "none":
        return None
    if mode == "spawn":
        return [rerun, "--port", port]
    if mode == "web":
        return [rerun, "--serve-web", "--port", port, "--web-viewer-port", str(RERUN_WEB_PORT)]
    if mode == "save":
        if save_path is None:
            raise ValueError("--viewer save needs --save FILE")
        return [rerun, "--serve-grpc", "--port", port, "--save", str(save_path)]
    raise ValueError(f"viewer must be one of {list(VIEWER_MODES)}, got {mode!r}")


class Stack:
    """The running stack: router, viewer and service children."""

    def __init__(
        self,
        services: Sequence[str],
        robot: str = keys.DEFAULT_ROBOT,
        data_dir: Path = Path("data"),
        router: str | None = None,
        listen: str = bus.DEFAULT_ENDPOINT,
        viewer: str = "none",
        save_path: Path | None = None,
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
        self.save_path = save_path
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
            GC_RERUN="none" if self.viewer == "none" else f"rerun+http://127.0.0.1:{RERUN_GRPC_PORT}/proxy",
            PYTHONUNBUFFERED="1",
        )
        env.setdefault("MUJOCO_GL", "egl")
        env.update(self.extra_env)
        return env

    def _say(self, line: str) -> None:
        with self._echo_lock:
            self.echo(line)

    def start(self) -> list[str]:
        """Start router, viewer and the services that exist; return the names started."""
        self.data_dir.mkdir(parents=True, exist_ok=True)
        if self.external_router is None:
            self.router = bus.Router([self.endpoint]).start()
            self._say(f"[graspcycle] zenoh router listening on {self.endpoint}")
        else:
            self._say(f"[graspcycle] using the zenoh router at {self.endpoint}")
        command = rerun_viewer_command(self.viewer, self.save_path)
        if command is not None:
            self.viewer_process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            where = {
                "web": f"http://127.0.0.1:{RERUN_WEB_PORT}",
                "save": str(self.save_path),
                "spawn": "a native viewer window",
            }[self.viewer]
            self._say(f"[graspcycle] Rerun viewer ({self.viewer}): {where}")
        started = []
        env = self.child_env()
        for name in self.services:
            if not service_exists(name):
                self._say(f"[graspcycle] service {name!r} does not exist yet ({service_module(name)}): skipped")
                continue
            command = [sys.executable, *service_command(name)[1:]]
            process = subprocess.Popen(
                command,
                env=env,
                stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                text=True,
                bufsize=1,
            )
            child = Child(name, process)
            self.children[name] = child
            threading.Thread(target=self._stream, args=(child,), daemon=True).start()
            started.append(name)
            self._say(f"[graspcycle] started {name} (pid {process.pid})")
        return started

    def _stream(self, child: Child) -> None:
        assert child.process.stdout is not None
        for line in child.process.stdout:
            line = line.rstrip("\n")
            child.tail.append(line)
            self._say(f"[{child.name}] {line}")

    def dead(self) -> list[Child]:
        """Children that exited and have not been reported yet (marks them reported)."""
        found = []
        for child in self.children.values():
            if not child.reported and child.process.poll() is not None:
                child.reported = True
                found.append(child)
        return found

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
            self.viewer_process.terminate()
            try:
                self.viewer_process.wait(timeout=STOP_GRACE_S)
            except subprocess.TimeoutExpired:
                self.viewer_process.kill()
        if self.router is not None:
            self.router.stop()
        self._say("[graspcycle] stopped")


def run_stack(stack: Stack) -> int:
    """Run until SIGINT/SIGTERM; return 0 on a clean stop, 1 if a service died."""
    stop = threading.Event()
    previous = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    died = False
    try:
        stack.start()
        if not stack.children:
            stack._say("[graspcycle] no services running; the router stays up until Ctrl-C")
        while not stop.wait(0.2):
            for child in stack.dead():
                stack.report_dead(child)
                died = True
    finally:
        stack.stop()
        for s, handler in previous.items():
            signal.signal(s, handler)
    return 1 if died else 0
