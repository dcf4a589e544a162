"""The artifact store: original files, stream Parquet files and model artifacts.

A local folder by default, or an S3-compatible bucket (``s3://bucket/prefix``) through fsspec.
Writes are atomic: a local write goes to a temporary file in the same folder and is renamed
into place; an S3 object appears only when its upload completes. A failed write leaves nothing.
"""

from __future__ import annotations

import hashlib
import io
import errno
import os
import shutil
import tempfile
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

import fsspec

CHUNK = 1024 * 1024


class StorageError(RuntimeError):
    """The artifact store could not complete an operation (disk full, bucket unreachable, …);
    ``no_space`` when it was for want of space."""

    def __init__(self, message: str, *, no_space: bool = False):
        self.no_space = no_space
        super().__init__(message)


@dataclass(frozen=True)
class StoredObject:
    key: str
    sha256: str
    size: int


class ArtifactStore:
    def __init__(self, url: str, s3_endpoint_url: str | None = None):
        self.url = url
        if "://" in url and not url.startswith("file://"):
            protocol, rest = url.split("://", 1)
            opts = {}
            if protocol == "s3" and s3_endpoint_url:
                opts["client_kwargs"] = {"endpoint_url": s3_endpoint_url}
            self.fs = fsspec.filesystem(protocol, **opts)
            self.root = rest.rstrip("/")
            self.local = False
        else:
            path = url[len("file://"):] if url.startswith("file://") else url
            self.fs = fsspec.filesystem("file")
            self.root = str(Path(path).expanduser().resolve())
            self.local = True
            Path(self.root).mkdir(parents=True, exist_ok=True)

    def _path(self, key: str) -> str:
        parts = [p for p in key.split("/") if p]
        if not parts or any(p in (".", "..") for p in parts):
            raise StorageError(f"invalid artifact key {key!r}")
        return f"{self.root}/{'/'.join(parts)}"

    def put_stream(self, key: str, src: BinaryIO, limit: int | None = None) -> StoredObject:
        """Copy ``src`` to ``key`` atomically, hashing as it goes. ``limit`` bounds the size."""
        digest = hashlib.sha256()
        size = 0
        dest = self._path(key)
        if self.local:
            folder = os.path.dirname(dest)
            os.makedirs(folder, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=folder, prefix=".part-")
            try:
                with os.fdopen(fd, "wb") as out:
                    for chunk in iter(lambda: src.read(CHUNK), b""):
                        size += len(chunk)
                        if limit is not None and size > limit:
                            raise StorageError(f"object larger than the limit of {limit} bytes")
                        digest.update(chunk)
                        out.write(chunk)
                    out.flush()
                    os.fsync(out.fileno())
                os.replace(tmp, dest)
            except OSError as exc:
                _silent_unlink(tmp)
                raise StorageError(f"could not write {key}: {exc.strerror or exc}",
                                   no_space=exc.errno == errno.ENOSPC) from exc
            except BaseException:
                _silent_unlink(tmp)
                raise
        else:
            try:
                with self.fs.open(dest, "wb") as out:
                    for chunk in iter(lambda: src.read(CHUNK), b""):
                        size += len(chunk)
                        if limit is not None and size > limit:
                            raise StorageError(f"object larger than the limit of {limit} bytes")
                        digest.update(chunk)
                        out.write(chunk)
            except StorageError:
                self.delete(key)
                raise
            except Exception as exc:  # network and permission errors from the remote filesystem
                self.delete(key)
                raise StorageError(f"could not write {key}: {exc}") from exc
        return StoredObject(key=key, sha256=digest.hexdigest(), size=size)

    def put_bytes(self, key: str, data: bytes) -> StoredObject:
        return self.put_stream(key, io.BytesIO(data))

    def put_file(self, key: str, path: str | Path) -> StoredObject:
        with open(path, "rb") as src:
            return self.put_stream(key, src)

    def open(self, key: str) -> BinaryIO:
        try:
            return self.fs.open(self._path(key), "rb")
        except FileNotFoundError:
            raise
        except OSError as exc:
            raise StorageError(f"could not read {key}: {exc}") from exc

    def read_bytes(self, key: str) -> bytes:
        with self.open(key) as f:
            return f.read()

    def iter_chunks(self, key: str) -> Iterator[bytes]:
        with self.open(key) as f:
            yield from iter(lambda: f.read(CHUNK), b"")

    def exists(self, key: str) -> bool:
        return self.fs.exists(self._path(key))

    def size(self, key: str) -> int:
        return int(self.fs.size(self._path(key)))

    def delete(self, key: str) -> None:
        """Delete one object; a missing key, or a key that is a folder (see ``delete_prefix``), is left."""
        try:
            self.fs.rm(self._path(key))
        except (FileNotFoundError, OSError, ValueError):  # fsspec: ValueError for a folder without recursive
            pass

    def delete_prefix(self, prefix: str) -> None:
        path = self._path(prefix)
        try:
            if self.fs.exists(path):
                self.fs.rm(path, recursive=True)
        except (FileNotFoundError, OSError):
            pass

    def local_path(self, key: str) -> Path | None:
        """The file's path when the store is a local folder (lets readers skip a copy)."""
        return Path(self._path(key)) if self.local else None

    def download_to(self, key: str, dest: str | Path) -> Path:
        dest = Path(dest)
        with self.open(key) as src, open(dest, "wb") as out:
            shutil.copyfileobj(src, out, CHUNK)
        return dest

    def list_keys(self, prefix: str = "") -> list[str]:
        base = self._path(prefix) if prefix else self.root
        if not self.fs.exists(base):
            return []
        found = self.fs.find(base)
        root = self.root.rstrip("/") + "/"
        keys = []
        for f in found:
            f = str(f)
            if self.local and os.path.basename(f).startswith(".part-"):
                continue
            rel = f[len(root):] if f.startswith(root) else f.split(self.root.lstrip("/"), 1)[-1].lstrip("/")
            keys.append(rel)
        return sorted(keys)

    def ping(self) -> None:
        """Raise StorageError when the store is unreachable or not writable."""
        key = f"_health/{uuid.uuid4().hex}"
        try:
            self.put_bytes(key, b"ok")
        finally:
            self.delete(key)


def _silent_unlink(path: str) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass


_stores: dict[str, ArtifactStore] = {}


def get_store() -> ArtifactStore:
    from backend.settings import get_settings

    s = get_settings()
    if s.artifact_url not in _stores:
        _stores[s.artifact_url] = ArtifactStore(s.artifact_url, s.s3_endpoint_url)
    return _stores[s.artifact_url]


def reset_stores() -> None:
    _stores.clear()
