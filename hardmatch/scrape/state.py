"""The SQLite state of a scrape: the category frontier, saved continuations and per-file status.

Every change that belongs together (a batch of listed members and the ``continue`` that follows
it; a batch of metadata decisions; one finished download) is one transaction, so a crawl killed
at any instant resumes where it stopped, repeats no finished work and loses nothing.

File statuses: ``listed`` -> ``kept`` | ``rejected`` | ``over_budget``; ``kept`` -> ``downloaded`` |
``failed`` (retried by the next run). Category statuses: ``subcats`` (listing subcategories),
``files`` (listing files), ``done``, ``excluded``.

The database runs in WAL mode with ``synchronous=NORMAL``: a killed process loses no committed
transaction; a power cut may lose the last few, which the next run simply does again.
"""
from __future__ import annotations

import json
import sqlite3
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

from ..errors import RunError

SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS categories (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    root TEXT NOT NULL, title TEXT NOT NULL, depth INTEGER NOT NULL, parent TEXT,
    status TEXT NOT NULL, reason TEXT NOT NULL DEFAULT '',
    sub_resume TEXT, file_resume TEXT,
    UNIQUE (root, title));
CREATE TABLE IF NOT EXISTS files (
    pageid INTEGER PRIMARY KEY, title TEXT NOT NULL, root TEXT NOT NULL, via TEXT NOT NULL,
    seq INTEGER NOT NULL, status TEXT NOT NULL, reason TEXT NOT NULL DEFAULT '',
    sha1 TEXT, record TEXT);
CREATE INDEX IF NOT EXISTS files_root_status ON files (root, status, seq);
CREATE INDEX IF NOT EXISTS files_sha1 ON files (sha1);
"""
STATE_VERSION = "1"


class State:
    """A state database (``<out>/state.sqlite``). Use from one thread only."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            self.db = sqlite3.connect(self.path, isolation_level=None)
            self.db.execute("PRAGMA journal_mode=WAL")
            self.db.execute("PRAGMA synchronous=NORMAL")
            self.db.executescript(SCHEMA)
        except sqlite3.DatabaseError as e:
            raise RunError(f"{self.path}: not a usable scrape state database ({e})") from None
        self.db.row_factory = sqlite3.Row

    def close(self) -> None:
        self.db.close()

    @contextmanager
    def tx(self) -> Iterator[sqlite3.Connection]:
        self.db.execute("BEGIN IMMEDIATE")
        try:
            yield self.db
        except BaseException:
            self.db.execute("ROLLBACK")
            raise
        self.db.execute("COMMIT")

    # -- meta -------------------------------------------------------------------------------
    def get_meta(self, key: str) -> str | None:
        row = self.db.execute("SELECT value FROM meta WHERE key=?", (key,)).fetchone()
        return None if row is None else row[0]

    def check_fingerprints(self, fingerprint: str, roots: dict[str, str]) -> bool:
        """Store the settings' fingerprint and each root category's on first use; later refuse
        other settings, or a root category whose depth/budget/exclusions/group changed. New root
        categories are accepted (a scrape can be extended). Returns True when this is a resume."""
        old = self.get_meta("fingerprint")
        resumed = old is not None
        if resumed and old != fingerprint:
            raise RunError(f"{self.path}: this output folder holds a scrape with other settings "
                           f"(fingerprint {old}, now {fingerprint}); use another --out or delete it")
        with self.tx() as db:
            if not resumed:
                db.execute("INSERT INTO meta VALUES ('fingerprint', ?), ('version', ?)", (fingerprint, STATE_VERSION))
            for title, fp in roots.items():
                row = db.execute("SELECT value FROM meta WHERE key=?", ("root:" + title,)).fetchone()
                if row is None:
                    db.execute("INSERT INTO meta VALUES (?, ?)", ("root:" + title, fp))
                elif row[0] != fp:
                    raise RunError(f"{self.path}: category {title!r} was scraped here with other settings "
                                   "(group, depth, budget or exclude); use another --out or restore them")
        return resumed

    # -- categories -----------------------------------------------------------------------------
    def add_category(self, db: sqlite3.Connection, root: str, title: str, depth: int, parent: str | None,
                     status: str, reason: str = "") -> bool:
        cur = db.execute("INSERT OR IGNORE INTO categories (root, title, depth, parent, status, reason) "
                         "VALUES (?, ?, ?, ?, ?, ?)", (root, title, depth, parent, status, reason))
        return cur.rowcount == 1

    def next_category(self, root: str) -> sqlite3.Row | None:
        return self.db.execute("SELECT * FROM categories WHERE root=? AND status IN ('subcats', 'files') "
                               "ORDER BY id LIMIT 1", (root,)).fetchone()

    def categories(self) -> list[dict]:
        return [dict(r) for r in self.db.execute(
            "SELECT root, title, depth, parent, status, reason FROM categories ORDER BY id")]

    # -- files ----------------------------------------------------------------------------------
    def next_seq(self, db: sqlite3.Connection) -> int:
        return int(db.execute("SELECT COALESCE(MAX(seq), 0) + 1 FROM files").fetchone()[0])

    def count(self, root: str, statuses: tuple[str, ...]) -> int:
        q = f"SELECT COUNT(*) FROM files WHERE root=? AND status IN ({','.join('?' * len(statuses))})"
        return int(self.db.execute(q, (root, *statuses)).fetchone()[0])

    def files_with_status(self, root: str, status: str, limit: int | None = None) -> list[sqlite3.Row]:
        q = "SELECT * FROM files WHERE root=? AND status=? ORDER BY seq"
        args: tuple[Any, ...] = (root, status)
        if limit is not None:
            q += " LIMIT ?"
            args += (limit,)
        return list(self.db.execute(q, args))

    def kept_with_sha1(self, db: sqlite3.Connection, sha1: str) -> int | None:
        row = db.execute("SELECT pageid FROM files WHERE sha1=? AND status IN ('kept', 'downloaded', 'failed') "
                         "LIMIT 1", (sha1,)).fetchone()
        return None if row is None else int(row[0])

    def set_file(self, db: sqlite3.Connection, pageid: int, status: str, reason: str = "",
                 sha1: str | None = None, record: dict | None = None) -> None:
        db.execute("UPDATE files SET status=?, reason=?, sha1=COALESCE(?, sha1), record=COALESCE(?, record) "
                   "WHERE pageid=?", (status, reason, sha1, None if record is None else json.dumps(record), pageid))

    def all_files(self) -> list[sqlite3.Row]:
        return list(self.db.execute("SELECT * FROM files ORDER BY seq"))

    def status_counts(self) -> dict[str, int]:
        return {r[0]: r[1] for r in self.db.execute("SELECT status, COUNT(*) FROM files GROUP BY status ORDER BY status")}
