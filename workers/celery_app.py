"""The one Celery app. It only carries work: the job row in the database is the truth.

Default broker: SQLite through kombu's SQLAlchemy transport (no server to install). It has no
fanout (so revoke/inspect don't reach workers) and never re-delivers a message a dead worker
had taken; Redis re-delivers unacknowledged messages after the visibility timeout. Hence the
job row carries cancellation, heartbeats and attempt tokens (see ``workers.runner``).
"""

from __future__ import annotations

from celery import Celery
from celery.signals import worker_process_init

from backend.settings import get_settings

TASK_NAME = "gse.run_job"


def make_app() -> Celery:
    app = Celery("gse", include=["workers.runner", "workers.lifecycle"])
    configure(app)
    return app


def configure(app: Celery) -> None:
    """(Re)apply the settings to the app: at import, and when tests switch labs."""
    s = get_settings()
    s.ensure_data_dir()
    app.conf.broker_url = s.broker_url
    if s.broker_url.startswith("sqla+"):
        # kombu hands these options to create_engine; workers.sqlite_broker makes polling cheap.
        from workers.sqlite_broker import install

        transport_options: dict = {"connect_args": {"timeout": 30}}
        install()
    else:
        transport_options = {"visibility_timeout": s.broker_visibility_timeout_s}
    app.conf.update(
        task_ignore_result=True,
        task_acks_late=True,
        task_reject_on_worker_lost=False,  # a lost job is the reaper's business, not a blind re-delivery
        worker_prefetch_multiplier=1,
        task_default_queue="short",
        task_serializer="json",
        accept_content=["json"],
        broker_transport_options=transport_options,
        broker_connection_retry_on_startup=True,
        broker_connection_max_retries=None,
        worker_hijack_root_logger=False,
        worker_send_task_events=False,
        worker_enable_remote_control=not s.broker_url.startswith("sqla+"),
        task_routes={TASK_NAME: {"queue": "short"}},
    )
    # Drop connections made for an earlier broker URL.
    if app._pool is not None:
        app._pool.force_close_all()
        app._pool = None
    if "amqp" in app.__dict__:
        app.amqp._producer_pool = None
    from kombu import pools

    pools.reset()


app = make_app()


@worker_process_init.connect
def _fresh_connections(**_kw) -> None:
    # Connections must not be shared across the prefork pool's fork: a pool process opens its own,
    # for the lab's database and for the broker (a parent job sends its children from here).
    from backend.db.session import dispose_all

    dispose_all(after_fork=True)
    try:
        from kombu.transport.sqlalchemy import Channel

        for engine, _session in list(Channel._engines.values()):
            engine.dispose(close=False)
        Channel._engines.clear()
    except ImportError:
        pass


QUEUES = ("short", "long")


def declare_queues() -> None:
    """Create the broker's queues up front (kombu's SQLite transport makes them lazily, and two
    processes making the same queue at once collide)."""
    from sqlalchemy.exc import IntegrityError

    for attempt in range(5):
        try:
            with app.connection_for_write() as conn:
                channel = conn.default_channel
                for q in QUEUES:
                    channel.queue_declare(queue=q, durable=True, auto_delete=False)
            return
        except IntegrityError:
            import time

            time.sleep(0.1 * (attempt + 1))
