"""Backups of a lab: every database row and every artifact, in one tar file.

The database part is logical (one JSON-lines member per table, in foreign-key order), so a
backup taken on SQLite restores onto PostgreSQL and back. A manifest records the schema
revision, row counts and each artifact's SHA-256; restore checks them all before it reports
success. Restore needs an empty lab (or ``wipe=True``) and runs in one transaction.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import io
import json
import tarfile
import tempfile
from pathlib import Path
from typing import Any

from sqlalchemy import Date, DateTime, delete, func, insert, select, text
from sqlalchemy.engine import Engine

from backend.db import migrate
from backend.db.models import Base
from backend.storage import ArtifactStore

FORMAT = "gse-lab-backup/1"


class BackupError(RuntimeError):
    pass


def _tables():
    return list(Base.metadata.sorted_tables)


def _encode(value: Any) -> Any:
    if isinstance(value, (dt.datetime, dt.date)):
        return value.isoformat()
    return value


def _decoder(column):
    t = column.type
    impl = getattr(t, "impl", t)
    if isinstance(impl, DateTime) or isinstance(t, DateTime):
        return lambda v: None if v is None else dt.datetime.fromisoformat(v)
    if isinstance(impl, Date) or isinstance(t, Date):
        return lambda v: None if v is None else dt.date.fromisoformat(v)
    return lambda v: v


def _add_bytes(tar: tarfile.TarFile, name: str, data: bytes) -> None:
    info = tarfile.TarInfo(name)
    info.size = len(data)
    info.mtime = int(dt.datetime.now().timestamp())
    tar.addfile(info, io.BytesIO(data))


def backup(engine: Engine, store: ArtifactStore, path: str | Path) -> dict[str, Any]:
    """Write the whole lab to ``path`` (a tar file); returns the manifest."""
    path = Path(path)
    tmp = path.with_name(path.name + ".part")
    manifest: dict[str, Any] = {"format": FORMAT, "created_at": dt.datetime.now(dt.timezone.utc).isoformat(),
                                "revision": None, "tables": {}, "artifacts": {}}
    try:
        with tarfile.open(tmp, "w") as tar:
            with engine.connect() as conn:
                # one read snapshot on PostgreSQL; SQLite reads in one transaction anyway
                if engine.dialect.name == "postgresql":
                    conn.execute(text("SET TRANSACTION ISOLATION LEVEL REPEATABLE READ"))
                manifest["revision"] = conn.execute(text("SELECT version_num FROM alembic_version")).scalar()
                for table in _tables():
                    buf = io.StringIO()
                    n = 0
                    for row in conn.execute(select(table).order_by(*table.primary_key.columns)):
                        buf.write(json.dumps({k: _encode(v) for k, v in row._mapping.items()}) + "\n")
                        n += 1
                    _add_bytes(tar, f"db/{table.name}.jsonl", buf.getvalue().encode())
                    manifest["tables"][table.name] = n
            for key in store.list_keys():
                if key.startswith("_health/"):
                    continue
                digest = hashlib.sha256()
                with tempfile.TemporaryFile() as spool:
                    for chunk in store.iter_chunks(key):
                        digest.update(chunk)
                        spool.write(chunk)
                    size = spool.tell()
                    spool.seek(0)
                    info = tarfile.TarInfo(f"artifacts/{key}")
                    info.size = size
                    tar.addfile(info, spool)
                manifest["artifacts"][key] = {"sha256": digest.hexdigest(), "size": size}
            _add_bytes(tar, "manifest.json", json.dumps(manifest, indent=2).encode())
        tmp.replace(path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return manifest


def _is_empty(engine: Engine) -> bool:
    with engine.connect() as conn:
        for table in _tables():
            if conn.execute(select(func.count()).select_from(table)).scalar():
                return False
    return True


def restore(engine: Engine, store: ArtifactStore, path: str | Path, url: str, *, wipe: bool = False) -> dict[str, Any]:
    """Restore a backup into this lab; refuses a lab that holds data unless ``wipe``."""
    path = Path(path)
    try:
        tar = tarfile.open(path, "r")
    except (OSError, tarfile.TarError) as exc:
        raise BackupError(f"{path}: not a readable backup ({exc})") from exc
    with tar:
        try:
            manifest = json.loads(tar.extractfile("manifest.json").read())
        except (KeyError, ValueError, AttributeError) as exc:
            raise BackupError(f"{path}: no valid manifest.json") from exc
        if manifest.get("format") != FORMAT:
            raise BackupError(f"{path}: unknown backup format {manifest.get('format')!r}")
        migrate.upgrade(url, manifest["revision"] or "head")
        if not _is_empty(engine) and not wipe:
            raise BackupError("this lab already holds data; restore into an empty lab (or pass --wipe)")
        # artifacts first (verified), then every row in one transaction
        for key, meta in manifest["artifacts"].items():
            member = tar.extractfile(f"artifacts/{key}")
            if member is None:
                raise BackupError(f"{path}: artifact {key} is missing")
            data = member.read()
            if hashlib.sha256(data).hexdigest() != meta["sha256"]:
                raise BackupError(f"{path}: artifact {key} is corrupt (SHA-256 mismatch)")
        with engine.begin() as conn:
            if wipe:
                for table in reversed(_tables()):
                    conn.execute(delete(table))
            for table in _tables():
                member = tar.extractfile(f"db/{table.name}.jsonl")
                lines = member.read().decode().splitlines() if member is not None else []
                if len(lines) != manifest["tables"].get(table.name, 0):
                    raise BackupError(f"{path}: table {table.name} has {len(lines)} rows, "
                                      f"the manifest says {manifest['tables'].get(table.name)}")
                decoders = {c.name: _decoder(c) for c in table.columns}
                rows = [{k: decoders[k](v) for k, v in json.loads(line).items() if k in decoders} for line in lines]
                for i in range(0, len(rows), 500):
                    conn.execute(insert(table), rows[i:i + 500])
            if engine.dialect.name == "postgresql":
                for table in _tables():
                    pk = list(table.primary_key.columns)
                    if len(pk) == 1 and pk[0].autoincrement is not False and pk[0].type.python_type is int:
                        conn.execute(text(
                            f"SELECT setval(pg_get_serial_sequence('{table.name}', '{pk[0].name}'), "
                            f"COALESCE((SELECT MAX({pk[0].name}) FROM {table.name}), 0) + 1, false)"))
        if wipe:
            for key in store.list_keys():
                store.delete(key)
        for key in manifest["artifacts"]:
            store.put_stream(key, tar.extractfile(f"artifacts/{key}"))
    return manifest


def backup_lab(path: str | Path) -> dict[str, Any]:
    """``backup`` of this lab (its database and artifact store) into ``path``."""
    from backend.db.session import get_engine
    from backend.storage import get_store

    return backup(get_engine(), get_store(), path)


def restore_lab(path: str | Path, *, wipe: bool = False) -> dict[str, Any]:
    """``restore`` of a backup into this lab (its database and artifact store)."""
    from backend.db.session import get_engine
    from backend.settings import get_settings
    from backend.storage import get_store

    return restore(get_engine(), get_store(), path, get_settings().database_url, wipe=wipe)
