"""``graspcycle learn FILES…`` and ``graspcycle bootstrap``: batch learning into the library.

Both run the learner's core in this process (no zenoh needed), with the durable outbox in
the data folder: what cannot be delivered now is sent by the next run or by the learner
service. Progress is a rich progress bar; the result a summary table.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from services.learner.__main__ import OUTBOX_FILE
from services.learner.batch import ImportRow, import_files
from services.learner.core import Learner
from services.learner.knowledge import Knowledge
from services.library.client import LibraryClient, LibraryError
from services.learner.mocap import MarkerMapping
from services.learner.outbox import Outbox

BOOTSTRAP_OBJECT_MARKER = "OBJ"
BOOTSTRAP_MAPPING = {"hand_back": "RPM", "thumb_side": "RPTS", "pinkie_side": "RPPS",
                     "fingertips": ["RTH", "RIN", "RMI", "RRI", "RPI"], "units": "mm",
                     "object": BOOTSTRAP_OBJECT_MARKER}
"""The demonstrator's C3D export uses the §5.4 marker names (``grasp.humanhand.MARKER_NAMES``),
plus one marker at the centre of the grasped object."""
TABLE_HEIGHT_M = 0.75


def _learner(data_dir: Path, client: LibraryClient, console: Console) -> Learner:
    knowledge = Knowledge()
    try:
        knowledge.rebuild(client)
    except LibraryError as exc:
        console.print(f"[yellow]library unreachable ({exc}); learning into the outbox only[/]")
    return Learner(knowledge, Outbox(data_dir / OUTBOX_FILE), lambda _event: None)


def _summary(rows: list[ImportRow], console: Console) -> int:
    table = Table(title="learned demonstrations")
    for column in ("file", "grasp", "time (s)", "status", "primitive", "version", "action", "reason"):
        table.add_column(column)
    for r in rows:
        colour = {"stored": "green", "queued": "yellow", "failed": "red"}.get(r.status, "")
        table.add_row(r.file, str(r.grasp or ""), f"{r.t_start:.2f}–{r.t_end:.2f}" if r.grasp else "",
                      f"[{colour}]{r.status}[/]", r.primitive, str(r.version or ""), r.action, r.reason[:80])
    console.print(table)
    counts = {s: sum(1 for r in rows if r.status == s) for s in ("stored", "queued", "failed")}
    console.print(", ".join(f"{n} {s}" for s, n in counts.items()))
    return 1 if counts["failed"] and not (counts["stored"] or counts["queued"]) else 0


def learn_files(files: list[Path], mapping_path: Path, library_url: str, token: str, data_dir: Path,
                hand_length_m: float | None = None, label: str | None = None,
                console: Console | None = None) -> int:
    """Import recordings with a marker mapping; 0 unless nothing at all could be learned."""
    console = console or Console()
    mapping = MarkerMapping.load(mapping_path)
    client = LibraryClient(library_url, token)
    learner = _learner(data_dir, client, console)
    rows: list[ImportRow] = []
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  console=console) as progress:
        task = progress.add_task("learning", total=len(files))
        for path in files:
            progress.update(task, description=f"learning {Path(path).name}")
            rows += import_files([path], mapping, learner, client, hand_length_m=hand_length_m, label=label)
            progress.advance(task)
    client.close()
    learner.outbox.close()
    return _summary(rows, console)


def demonstrator_recordings(out_dir: Path, seed: int = 0, types: tuple[str, ...] | None = None
                            ) -> list[tuple[str, Path]]:
    """One C3D file per Table 8.2 type, exported as the simulated demonstrator does
    (``grasp.synth`` motion on a medium catalog object, markers written by robot_sim's exporter),
    with an object marker as a mocap session with a marked object has."""
    from scipy.spatial.transform import Rotation

    from grasp import objects, synth
    from grasp.taxonomy import TABLE_8_2_TYPES
    from services.robot_sim.c3d import write_markers_c3d

    rng = np.random.default_rng(seed)
    out_dir.mkdir(parents=True, exist_ok=True)
    files = []
    for n, grasp_type in enumerate(types or TABLE_8_2_TYPES):
        candidates = [o for o in objects.catalog().values() if grasp_type in o.grasp_types]
        medium = [o for o in candidates if o.size == "medium"] or candidates
        obj = medium[0]
        position = np.array([0.55, 0.0, TABLE_HEIGHT_M + obj.rest_height])
        object_pose = objects.pose_matrix(position, np.array([1.0, 0.0, 0.0, 0.0]))
        grasp_world = object_pose @ obj.grasps[grasp_type].hand_pose
        start = grasp_world.copy()
        start[:3, 3] += np.array([-0.25, -0.2, 0.1])
        start[:3, :3] = Rotation.from_rotvec(rng.normal(0.0, 0.1, 3)).as_matrix() @ grasp_world[:3, :3]
        motion = synth.generate_demonstration(grasp_type, obj, object_pose, start, seed=seed + n, rate_hz=100.0)
        path = out_dir / f"{grasp_type}.c3d"
        markers = np.concatenate([motion.markers, motion.object_pose[:, None, :3, 3]], axis=1)
        write_markers_c3d(path, markers, motion.rate_hz, (*motion.marker_names, BOOTSTRAP_OBJECT_MARKER))
        files.append((grasp_type, path))
    return files


def bootstrap(library_url: str, token: str, data_dir: Path, seed: int = 0, force: bool = False,
              console: Console | None = None, types: tuple[str, ...] | None = None) -> int:
    """Fill an empty library with the twelve Table 8.2 types (or ``types``) learned from
    demonstrator recordings."""
    console = console or Console()
    client = LibraryClient(library_url, token)
    try:
        existing = client.primitives()
    except LibraryError as exc:
        console.print(f"[red]cannot reach the library: {exc}[/]")
        return 2
    if existing and not force:
        console.print(f"the library already holds {len(existing)} primitives; nothing to do (--force to add)")
        return 0
    learner = _learner(data_dir, client, console)
    mapping = MarkerMapping.from_dict(BOOTSTRAP_MAPPING)
    rows: list[ImportRow] = []
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  console=console) as progress:
        task = progress.add_task("exporting demonstrations", total=None)
        recordings = demonstrator_recordings(data_dir / "bootstrap", seed, types)
        progress.update(task, total=len(recordings), completed=0)
        for grasp_type, path in recordings:
            progress.update(task, description=f"learning {grasp_type}")
            rows += import_files([path], mapping, learner, client, label=grasp_type)
            progress.advance(task)
    client.close()
    learner.outbox.close()
    return _summary(rows, console)
