"""One settings object, read from the environment (prefix ``GSE_``) and an optional ``.env``.

One-machine defaults: everything lives under ``GSE_DATA_DIR`` (``./var``): a SQLite database,
a SQLite-backed Celery broker (kombu's SQLAlchemy transport) and a local artifact folder.
PostgreSQL, Redis and ``s3://`` URLs work unchanged.
"""

from __future__ import annotations

import secrets
from functools import lru_cache
from pathlib import Path

from pydantic import Field, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="GSE_", env_file=".env", extra="ignore")

    data_dir: Path = Path("./var")
    database_url: str = ""  # default: sqlite:///<data_dir>/gse.db
    broker_url: str = ""  # default: sqla+sqlite:///<data_dir>/broker.db
    artifact_url: str = ""  # default: <data_dir>/artifacts (a folder) or s3://bucket/prefix
    secret_key: str = ""  # default: generated once and kept in <data_dir>/secret_key

    host: str = "127.0.0.1"
    port: int = 8000
    upload_limit_mb: float = 512.0
    session_hours: float = 12.0
    api_threads: int = Field(default=40, ge=1, le=1000,
                             description="threads of the API process for blocking work (database, files)")
    cookie_secure: bool = False  # set true behind HTTPS
    # Extra options for an S3-compatible store (fsspec/s3fs), e.g. a MinIO endpoint.
    s3_endpoint_url: str | None = None

    # Jobs
    job_heartbeat_s: float = 5.0
    job_stale_after_s: float = 30.0  # a running job whose heartbeat is older is taken as lost
    job_max_attempts: int = 3
    max_queued_jobs_per_user: int = 1000  # jobs one user may have waiting (429 past it)
    reaper_interval_s: float = 10.0
    # a worker node restarts itself in place when a job message waited this long in it while a pool
    # process was free (its pool takes no work: workers.lifecycle.PoolWatch); 0: never
    worker_wedged_s: float = Field(default=60.0, ge=0)
    broker_visibility_timeout_s: int = 6 * 3600  # above the longest job (Redis re-delivery)
    keep_alive_s: float = Field(default=75.0, gt=0, le=3600)  # idle keep-alive connections (nginx's default)
    # CPU priority of worker processes (nice 0–19): above the web process's 0, so pages and the API
    # stay responsive while a study computes on the same cores
    worker_nice: int = Field(default=10, ge=0, le=19)
    # the web process builds the comparison's and the newest studies' figures this often after the data
    # changed (frontend/warm.py), so their first visit finds them built; 0: off
    page_warm_interval_s: float = Field(default=3.0, ge=0)

    # Viewer
    viewer_idle_s: float = 600.0
    viewer_max_per_user: int = 4  # 3D view servers one user may have running at once

    log_level: str = "info"

    demo_seed: int = Field(default=7, description="seed used for the demo data")

    @model_validator(mode="after")
    def _defaults(self) -> "Settings":
        self.data_dir = Path(self.data_dir).expanduser().resolve()
        if not self.database_url:
            self.database_url = f"sqlite:///{self.data_dir / 'gse.db'}"
        if not self.broker_url:
            self.broker_url = f"sqla+sqlite:///{self.data_dir / 'broker.db'}"
        if not self.artifact_url:
            self.artifact_url = str(self.data_dir / "artifacts")
        return self

    @property
    def upload_limit_bytes(self) -> int:
        return int(self.upload_limit_mb * 1024 * 1024)

    def ensure_data_dir(self) -> None:
        """The data folder, readable by the lab's own account only (0700), and files this process
        creates from now on 0600 (umask 077): the database, its WAL, the broker's file and the
        stored artifacts hold session and CSRF tokens and subjects' data."""
        import os

        os.umask(0o077)
        self.data_dir.mkdir(parents=True, exist_ok=True, mode=0o700)
        try:
            self.data_dir.chmod(0o700)
        except OSError:  # not ours to change (a mounted volume): leave it
            pass

    def resolved_secret_key(self) -> str:
        if self.secret_key:
            return self.secret_key
        self.ensure_data_dir()
        path = self.data_dir / "secret_key"
        if not path.exists():
            path.write_text(secrets.token_urlsafe(48))
            path.chmod(0o600)
        self.secret_key = path.read_text().strip()
        return self.secret_key


@lru_cache
def get_settings() -> Settings:
    return Settings()


def reset_settings_cache() -> None:
    get_settings.cache_clear()
