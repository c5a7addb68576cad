"""Wire benchmark: CameraFrame encode+decode time and pub→sub latency through a router.

Two client sessions on loopback talk through an in-process router, as services do
under ``graspcycle up``. Latency is measured per message (publish to the subscriber's
decoded callback), one message in flight at a time; figures are medians.
"""

from __future__ import annotations

import socket
import statistics
import threading
import time
from collections.abc import Sequence

import numpy as np

from bench.common import median_time, parse_args, write_result
from proto import CameraFrame, Clock, bus


def free_endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def camera_frame(rng: np.random.Generator) -> CameraFrame:
    return CameraFrame(
        eye="left",
        kind="foveal",
        image=rng.integers(0, 256, (480, 640, 3), dtype=np.uint8),
        K=np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]]),
        T_base_cam=np.eye(4),
    )


def latencies(message, count: int, endpoint: str) -> list[float]:
    """Seconds from put to the decoded callback, ``count`` times, one in flight."""
    arrived = threading.Event()
    received_at = [0.0]

    def on_message(_msg, _key) -> None:
        received_at[0] = time.perf_counter()
        arrived.set()

    with bus.Router([endpoint]):
        sender, receiver = bus.open_session([endpoint]), bus.open_session([endpoint])
        try:
            bus.subscribe(receiver, "gc/bench/latency", type(message), on_message)
            publisher = bus.Publisher(sender, "gc/bench/latency")
            time.sleep(0.5)
            samples = []
            for i in range(count + 5):
                arrived.clear()
                sent_at = time.perf_counter()
                publisher.put(message)
                if not arrived.wait(5.0):
                    raise RuntimeError("a benchmark message was lost")
                if i >= 5:
                    samples.append(received_at[0] - sent_at)
            return samples
        finally:
            sender.close()
            receiver.close()


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args("proto", argv, __doc__)
    rng = np.random.default_rng(args.seed)
    frame = camera_frame(rng)
    repeats, small_n, image_n = (5, 50, 10) if args.quick else (15, 500, 100)
    encode_decode_s = median_time(lambda: CameraFrame.decode(frame.encode()), repeats=repeats, inner=10)
    small = latencies(Clock(stamp_ns=1, mode="fast"), small_n, free_endpoint())
    image = latencies(frame, image_n, free_endpoint())
    figures = {
        "encode_decode_image_ms": round(encode_decode_s * 1e3, 3),
        "latency_small_us_p50": round(statistics.median(small) * 1e6, 1),
        "latency_small_us_p95": round(float(np.percentile(small, 95)) * 1e6, 1),
        "latency_image_ms_p50": round(statistics.median(image) * 1e3, 3),
        "latency_image_ms_p95": round(float(np.percentile(image, 95)) * 1e3, 3),
        "image_bytes": int(frame.image.nbytes),
        "samples": {"small": len(small), "image": len(image)},
    }
    path = write_result(args, "proto", figures)
    print(f"wrote {path}: {figures}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
