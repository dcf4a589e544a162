"""The embedded broker's channel (workers.sqlite_broker): kombu's messages, order and single delivery,
with a cheap empty poll, WAL mode and consumed messages swept."""

from __future__ import annotations

import datetime as dt
import threading
from queue import Empty

import pytest
from kombu import Connection
from sqlalchemy import text

from workers import sqlite_broker


@pytest.fixture()
def broker_url(tmp_path):
    sqlite_broker.install()
    return f"sqla+sqlite:///{tmp_path / 'broker.db'}"


def _channel(url):
    conn = Connection(url, transport_options={"connect_args": {"timeout": 30}})
    ch = conn.default_channel
    ch.queue_declare(queue="short", durable=True, auto_delete=False)
    return conn, ch


def _put(ch, body):
    ch._put("short", {"body": body, "headers": {}, "properties": {}})


def _drain(ch) -> list[str]:
    out = []
    while True:
        try:
            out.append(ch._get("short")["body"])
        except Empty:
            return out


def test_sqla_urls_use_the_lab_channel_in_wal_mode(broker_url):
    conn, ch = _channel(broker_url)
    with conn:
        assert isinstance(ch, sqlite_broker.Channel)
        assert ch.session.execute(text("PRAGMA journal_mode")).scalar() == "wal"
        assert conn.transport.polling_interval == sqlite_broker.POLL_S


def test_messages_come_oldest_first_once_each_and_an_empty_queue_says_empty(broker_url):
    conn, ch = _channel(broker_url)
    with conn:
        with pytest.raises(Empty):
            ch._get("short")
        for i in range(5):
            _put(ch, str(i))
        assert _drain(ch) == ["0", "1", "2", "3", "4"]
        rows = ch.session.execute(text("SELECT visible, timestamp, version FROM kombu_message")).all()
        ch.session.commit()
        assert len(rows) == 5 and all(not r.visible and r.timestamp is not None and r.version == 2 for r in rows)
        # a message restored by kombu (put again) is delivered again, after the others
        _put(ch, "5")
        _put(ch, "0")
        assert _drain(ch) == ["5", "0"]


def test_two_consumers_racing_get_every_message_exactly_once(broker_url):
    conn, ch = _channel(broker_url)
    with conn:
        for i in range(200):
            _put(ch, str(i))
    got: list[list[str]] = [[], []]

    def consume(k):
        c, mine = _channel(broker_url)
        with c:
            for _ in range(400):
                try:
                    got[k].append(mine._get("short")["body"])
                except Empty:
                    if len(got[0]) + len(got[1]) >= 200:
                        return

    threads = [threading.Thread(target=consume, args=(k,)) for k in (0, 1)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=60)
    both = got[0] + got[1]
    assert sorted(both, key=int) == [str(i) for i in range(200)]
    assert got[0] and got[1]  # both took part


def test_the_sweep_removes_old_consumed_messages_only(broker_url, monkeypatch):
    conn, ch = _channel(broker_url)
    with conn:
        for i in range(4):
            _put(ch, str(i))
        assert _drain(ch)[:2] == ["0", "1"]
        _put(ch, "pending")
        old = dt.datetime.now() - dt.timedelta(seconds=sqlite_broker.KEEP_CONSUMED_S + 60)
        ch.session.execute(text("UPDATE kombu_message SET timestamp = :t WHERE id <= 2"), {"t": old})
        ch.session.commit()
        monkeypatch.setattr(ch, "_next_sweep", 0.0)
        assert ch._get("short")["body"] == "pending"  # the poll that sweeps still delivers
        left = ch.session.execute(text("SELECT id, visible FROM kombu_message ORDER BY id")).all()
        ch.session.commit()
        assert [r.id for r in left] == [3, 4, 5]
        assert all(not r.visible for r in left)
