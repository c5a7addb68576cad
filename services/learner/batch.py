"""Batch import of recorded demonstrations (``graspcycle learn FILES…``, DESIGN §5 learner).

Each file (C3D or Qualisys TSV) is read and mapped (:mod:`services.learner.mocap`), every
grasp in it is found by running the online detector over the recording (a recording may
hold several: approach, grasp, lift and place, return, next grasp …; the detector accepts a
window only if the fingers open after the hand's speed peak and then close, so returns and
releases are skipped), each grasp is cut out with all its markers (the hand frame then comes
from Eq 5.23), learned and stored through the outbox. Gaps are filled by
``grasp.demo.fill_gaps`` inside the learning. A file that cannot be read, and a grasp that
cannot be learned, become a row of the summary with the reason; the import goes on.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from grasp.demo import Demonstration
from services.learner.core import Learner
from services.learner.detect import DemonstrationDetector, DetectorConfig, Ended, Failed
from services.library.client import LibraryClient
from services.learner.mocap import OBJECT_MARKER, MarkerMapping, MocapError, read_recording, to_demonstration

MOCAP_DETECTOR = DetectorConfig(start_speed=0.08, rest_speed=0.03, settle_speed=0.05, rest_hold_s=0.2,
                                max_gap_s=0.25, min_closure_m=0.003)
"""Mocap is precise (sub-millimetre noise at 100 Hz), so rest, motion and closure thresholds are
tighter (a power wrap of a large cylinder closes by only 4–5 mm after its maximum aperture)."""


@dataclass(frozen=True)
class ImportRow:
    """One line of the summary table."""

    file: str
    grasp: int
    t_start: float
    t_end: float
    status: str
    """stored, queued (library unreachable: in the outbox), failed, skipped."""
    primitive: str = ""
    version: int = 0
    action: str = ""
    reason: str = ""


def find_grasps(demo: Demonstration, config: DetectorConfig = MOCAP_DETECTOR) -> tuple[list[tuple[int, int]], list[Failed]]:
    """Frame ranges ``[start, stop)`` of every grasp in a long recording, and the rejected windows.

    The object is the mapped object marker's track (``markers["object"]``, it moves when the
    object is lifted), else the demonstration's fixed ``object_position``, else unknown."""
    detector = DemonstrationDetector(config, source=demo.source, hand_length_m=demo.hand_length_m)
    stamps = np.round((demo.t - demo.t[0]) * 1e9).astype(np.int64)
    track = demo.markers.get(OBJECT_MARKER)
    ranges, rejected = [], []
    for k, stamp in enumerate(stamps):
        tips = demo.fingertips[k]
        detector.on_fingertips(int(stamp), np.nan_to_num(tips), ~np.isfinite(tips).all(axis=1))
        where = track[k] if track is not None else demo.object_position
        if where is not None and np.isfinite(where).all():
            detector.on_objects(where[None], [OBJECT_MARKER])
        hand = demo.hand_position[k]
        for event in detector.on_hand(int(stamp), np.nan_to_num(hand), not np.isfinite(hand).all()):
            if isinstance(event, Ended):
                start = int(np.searchsorted(stamps, event.t0_ns))
                ranges.append((start, k + 1))
            elif isinstance(event, Failed):
                rejected.append(event)
    return ranges, rejected


def import_files(paths: Iterable[str | Path], mapping: MarkerMapping, learner: Learner, client: LibraryClient | None,
                 *, hand_length_m: float | None = None, label: str | None = None,
                 progress: Callable[[str], None] | None = None) -> list[ImportRow]:
    """Import every recording; deliver to the library after each grasp (if ``client``)."""
    rows: list[ImportRow] = []
    for path in paths:
        name = Path(path).name
        if progress:
            progress(name)
        try:
            demo = to_demonstration(read_recording(path), mapping, hand_length_m)
            ranges, rejected = find_grasps(demo)
        except (MocapError, ValueError) as exc:
            rows.append(ImportRow(name, 0, 0.0, 0.0, "failed", reason=str(exc)))
            continue
        if not ranges:
            why = "; ".join(sorted({f.reason for f in rejected})) or "the hand never moved and stopped"
            rows.append(ImportRow(name, 0, 0.0, 0.0, "failed", reason=f"no grasp found ({why})"))
            continue
        source = "c3d" if Path(path).suffix.lower() == ".c3d" else "qualisys_tsv"
        for n, (start, stop) in enumerate(ranges, 1):
            cut = demo.slice(start, stop)
            grasp_label = label or mapping.label
            outcome = learner.learn(
                cut, f"{Path(path).stem}#{n}", label={"grasp_type": grasp_label} if grasp_label else None,
                object_id="unknown", source=source,
                provenance={"file": str(path), "frames": [start, stop], "mapping": mapping.to_dict()})
            t0, t1 = float(demo.t[start]), float(demo.t[stop - 1])
            if outcome.failed:
                rows.append(ImportRow(name, n, t0, t1, "failed", reason=outcome.failed))
                continue
            status, version, reason = "queued", 0, "library unreachable; kept in the outbox"
            if client is not None:
                for delivery in learner.deliver(client):
                    if delivery.job.job_id == outcome.job.job_id:
                        if delivery.ok:
                            status, version, reason = "stored", delivery.job.version_number or 0, ""
                        elif delivery.rejected:
                            status, reason = "failed", delivery.error
                        else:
                            reason = f"library unreachable ({delivery.error}); kept in the outbox"
            rows.append(ImportRow(name, n, t0, t1, status, outcome.decision.primitive, version,
                                  "created" if outcome.decision.create else "updated", reason))
    return rows
