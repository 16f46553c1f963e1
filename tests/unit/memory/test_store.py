"""The SQLite store: WAL, append-only batches, snapshots, cascading deletes, clear errors."""

from __future__ import annotations

import sqlite3

import pytest

from services.memory.store import Store
from shared.errors import Unavailable


def test_round_trip(tmp_path):
    st = Store(tmp_path / "m.sqlite")
    assert st._db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    st.put_episode("e1", b'{"init":1}', "h1", 1)
    st.put_episode("e2", b'{"init":2}', "h2", 2)
    for step in range(5):
        st.append_batch("e1", step, f"b{step}".encode(), b"snap" if step == 2 else None)
    (e1, e2) = st.episodes()
    assert (e1.episode_id, e1.init_hash, e1.snapshot_step, e1.snapshot) == ("e1", "h1", 2, b"snap")
    assert e2.snapshot is None
    assert list(st.batches("e1")) == [b"b0", b"b1", b"b2", b"b3", b"b4"]
    assert list(st.batches("e1", after_step=2)) == [b"b3", b"b4"]
    st.delete_episode("e1")
    assert [e.episode_id for e in st.episodes()] == ["e2"] and list(st.batches("e1")) == []
    st.close()


def test_a_step_is_stored_once(tmp_path):
    st = Store(tmp_path / "m.sqlite")
    st.put_episode("e1", b"{}", "h", 1)
    st.append_batch("e1", 0, b"b0", None)
    with pytest.raises(Unavailable, match="UNIQUE"):
        st.append_batch("e1", 0, b"again", b"snap")
    assert list(st.batches("e1")) == [b"b0"] and st.episodes()[0].snapshot is None  # rolled back together


def test_committed_rows_are_visible_to_a_new_connection(tmp_path):
    st = Store(tmp_path / "m.sqlite")
    st.put_episode("e1", b"{}", "h", 1)
    st.append_batch("e1", 0, b"b0", None)
    other = sqlite3.connect(str(tmp_path / "m.sqlite"))
    assert other.execute("SELECT count(*) FROM batches").fetchone()[0] == 1


def test_a_store_of_another_schema_version_is_refused(tmp_path):
    Store(tmp_path / "m.sqlite").close()
    db = sqlite3.connect(str(tmp_path / "m.sqlite"))
    db.execute("UPDATE meta SET value='99' WHERE key='schema_version'")
    db.commit()
    with pytest.raises(Unavailable, match="schema version 99"):
        Store(tmp_path / "m.sqlite")


def test_an_unusable_path_is_a_clear_error(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(Unavailable, match="memory store"):
        Store(tmp_path / "file" / "m.sqlite")
