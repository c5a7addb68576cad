"""Mocap readers (C3D, Qualisys TSV), the marker mapping, and the batch import into a real library."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from grasp.humanhand import MARKER_NAMES
from services.learner.batch import find_grasps, import_files
from services.learner.core import Learner
from services.learner.knowledge import Knowledge
from services.library.client import LibraryClient
from services.learner.mocap import (MarkerMapping, MocapError, axes_matrix, read_c3d, read_qualisys_tsv,
                                    read_recording, to_demonstration)
from services.learner.outbox import Outbox
from services.library.testing import LibraryServer
from tests.learner_fixtures import (MAPPING, concatenate, grasp_demo, marker_tracks, reversed_demo, with_gaps,
                                    write_c3d, write_qualisys_tsv)


@pytest.fixture(scope="module")
def demo():
    return grasp_demo(rate_hz=100.0, markers=True)


@pytest.mark.parametrize("writer,reader", [(write_c3d, read_c3d), (write_qualisys_tsv, read_qualisys_tsv)])
def test_recording_round_trip_keeps_markers_and_gaps(tmp_path, demo, writer, reader):
    markers = with_gaps(marker_tracks(demo), 100.0)
    path = writer(tmp_path / ("rec.c3d" if writer is write_c3d else "rec.tsv"), demo.t, markers)
    rec = reader(path)
    assert set(rec.markers) == set(markers)
    assert np.allclose(rec.t - rec.t[0], demo.t - demo.t[0])
    for name, xyz in markers.items():
        gap = ~np.isfinite(xyz).all(axis=1)
        assert (~np.isfinite(rec.markers[name]).all(axis=1) == gap).all(), name
        assert np.allclose(rec.markers[name][~gap], 1000 * xyz[~gap], atol=1e-3)


def test_mapping_converts_units_and_axes(tmp_path, demo):
    markers = marker_tracks(demo)
    # a Y-up file: file (x, y, z) = our (x, z, -y)
    file_markers = {k: np.stack([v[:, 0], v[:, 2], -v[:, 1]], axis=1) for k, v in markers.items()}
    path = write_c3d(tmp_path / "yup.c3d", demo.t, file_markers)
    mapping = MarkerMapping.from_dict(MAPPING | {"axes": ["x", "-z", "y"]})
    out = to_demonstration(read_recording(path), mapping)
    assert out.source == "mocap" and set(out.markers) == set(MARKER_NAMES)
    assert np.allclose(out.hand_position, demo.hand_position, atol=1e-6)
    assert np.allclose(out.fingertips, demo.fingertips, atol=1e-6)
    assert np.allclose(out.markers["RMI"], demo.fingertips[:, 2], atol=1e-6)


@pytest.mark.parametrize("change,message", [
    ({"fingertips": ["a", "b"]}, "five marker names"),
    ({"units": "inch"}, "units must be one of"),
    ({"axes": ["x", "x", "z"]}, "right-handed"),
    ({"axes": ["x", "y", "-z"]}, "right-handed"),
    ({"hand_length_m": 190}, "hand_length_m"),
    ({"colour": "red"}, "unknown keys"),
    ({"thumb_side": "RPM"}, "mapped twice"),
])
def test_bad_mapping_is_refused_with_the_reason(change, message):
    with pytest.raises(MocapError, match=message):
        MarkerMapping.from_dict(MAPPING | change)


def test_unreadable_files_give_clear_errors(tmp_path, demo):
    (tmp_path / "junk.c3d").write_bytes(b"not a c3d file at all" * 10)
    with pytest.raises(MocapError, match="not a readable C3D"):
        read_c3d(tmp_path / "junk.c3d")
    (tmp_path / "bad.tsv").write_text("NO_OF_FRAMES\t3\nFREQUENCY\t100\n1\t2\t3\n")
    with pytest.raises(MocapError, match="MARKER_NAMES"):
        read_qualisys_tsv(tmp_path / "bad.tsv")
    path = write_qualisys_tsv(tmp_path / "short.tsv", demo.t, marker_tracks(demo))
    path.write_text(path.read_text().replace("NO_OF_FRAMES\t260", "NO_OF_FRAMES\t9999"))
    with pytest.raises(MocapError, match="header says 9999 frames"):
        read_qualisys_tsv(path)
    rec = read_recording(write_c3d(tmp_path / "ok.c3d", demo.t, marker_tracks(demo)))
    with pytest.raises(MocapError, match="not in the recording"):
        to_demonstration(rec, MarkerMapping.from_dict(MAPPING | {"hand_back": "NOPE"}))
    assert axes_matrix(("x", "y", "z")).tolist() == np.eye(3).tolist()


@pytest.mark.parametrize("object_marker", [True, False])
def test_every_grasp_of_a_long_recording_is_found(demo, object_marker):
    long = concatenate(demo, reversed_demo(demo), demo)
    if not object_marker:
        long = replace(long, object_position=None)
    ranges, rejected = find_grasps(long)
    n = demo.n_frames
    assert len(ranges) == 2, (ranges, rejected)
    (a0, a1), (b0, b1) = ranges
    assert a1 <= n < 2 * n < b1 and a1 <= b0  # one grasp in the first third, one in the last
    # with an object the return never starts a window (it moves away); without, it is rejected
    assert [r.code for r in rejected] == ([] if object_marker else ["no_closure"])


def test_batch_import_of_c3d_and_tsv_with_gaps_stores_every_grasp(tmp_path, demo):
    long = concatenate(demo, reversed_demo(demo), demo)
    c3d = write_c3d(tmp_path / "session.c3d", long.t, with_gaps(marker_tracks(long), 100.0, seed=1))
    tsv = write_qualisys_tsv(tmp_path / "single.tsv", demo.t, with_gaps(marker_tracks(demo), 100.0, seed=2))
    (tmp_path / "map.json").write_text(json.dumps(MAPPING))
    mapping = MarkerMapping.load(tmp_path / "map.json")
    events = []
    with LibraryServer(tmp_path / "library") as library:
        client = LibraryClient(library.url, library.token)
        knowledge = Knowledge()
        knowledge.rebuild(client)
        learner = Learner(knowledge, Outbox(tmp_path / "outbox.db"), events.append)
        rows = import_files([c3d, tsv, tmp_path / "missing.c3d"], mapping, learner, client, label="prismatic_wrap")
        assert [(r.file, r.grasp, r.status) for r in rows] == [
            ("session.c3d", 1, "stored"), ("session.c3d", 2, "stored"), ("single.tsv", 1, "stored"),
            ("missing.c3d", 0, "failed")]
        assert "no such file" in rows[-1].reason
        assert [r.action for r in rows[:3]] == ["created", "updated", "updated"]
        versions = client.versions("prismatic-wrap")
        assert [v["number"] for v in versions] == [1, 2, 3]
        latest = client.version("prismatic-wrap", "latest")
        assert latest["payload"]["demonstrations_merged"] == 3
        demo_record = client.demonstration(latest["demonstrations"][0])
        assert demo_record["source"] == "qualisys_tsv" and demo_record["modality"] == "mocap"
        assert demo_record["data"]["file"] == str(tsv)
        assert demo_record["data"]["mapping"]["fingertips"] == MAPPING["fingertips"]
        stored = demo_record["data"]["demonstration"]
        assert stored["fingertips"][0][0] is not None
        assert any(c is None for frame in stored["fingertips"] for tip in frame for c in tip), "gaps are kept"
        client.close()
