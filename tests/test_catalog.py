"""The catalogue of recordings: safe partition keys, one row per file, damaged files kept."""

import hashlib
import shutil

from skillbank.recordings.catalog import KEY_PATTERN, describe, discover, partition_key


def test_partition_keys_are_safe_and_distinct(tmp_path):
    names = ["plain-01.mcap", "with space.mcap", "ünïcode.mcap", "a..b.mcap", "pipe|x.mcap", "_lead.mcap", "x" * 120 + ".mcap"]
    for name in names:
        (tmp_path / name).write_bytes(b"")
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "plain-01.mcap").write_bytes(b"")  # same name, other folder
    found = discover(tmp_path)
    assert len(found) == len(names) + 1
    assert all(KEY_PATTERN.match(k) and ".." not in k for k in found)
    assert "plain-01" in found
    assert partition_key(tmp_path / "with space.mcap") == partition_key(tmp_path / "with space.mcap")


def test_catalogue_row_of_a_simulated_recording(small_session):
    home, specs, results = small_session
    spec, result = specs[-1], results[-1]
    row = describe(spec.recording_id, result.path)
    assert row["sha256"] == hashlib.sha256(result.path.read_bytes()).hexdigest()
    assert row["truncated"] is False and row["error"] == ""
    assert row["kind"] == "task" and row["label"] == "flow" and row["demonstrator"] == "novice"
    assert row["skill_sequence"] == ["line_px", "updown_z", "circle_ccw"]
    assert row["message_counts"] == [row["n_messages"] // 3] * 3
    assert abs(row["duration_s"] - result.duration_s) < 2e-3
    assert row["has_pose"] and row["joint_limit_violations"] == 0


def test_a_file_cut_short_is_marked_truncated_salvaged_and_left_untouched(small_session, tmp_path):
    home, specs, results = small_session
    data = results[0].path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    before = hashlib.sha256(cut.read_bytes()).hexdigest()
    row = describe("cut", cut)
    assert row["truncated"] is True and "damaged, salvaged whole chunks" in row["error"]
    full = describe("full", results[0].path)["n_messages"]
    assert 0.3 * full < row["n_messages"] < 0.6 * full  # whole chunks before the cut
    assert hashlib.sha256(cut.read_bytes()).hexdigest() == before
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not mcap")
    row = describe("junk", junk)
    assert row["truncated"] and row["n_messages"] == 0 and "no readable messages" in row["error"]
