"""A fork never copies SQLite's mutexes while another thread holds them (``workers.forkgate``): the
worker's main process forks pool processes while its broker poll, reaper and heartbeat threads use
SQLite, and a pool process forked at the wrong moment hung at its first statement."""

from __future__ import annotations

import os
import signal
import sqlite3
import threading
import time

from workers import forkgate


def _hammer(path: str, stop: threading.Event, gated: bool) -> None:
    con = sqlite3.connect(path, check_same_thread=False, timeout=30)
    con.execute("PRAGMA journal_mode=WAL")
    while not stop.is_set():
        time.sleep(0.0005)
        if gated:
            with forkgate.inside():
                con.execute("INSERT INTO t VALUES (1)")
                con.commit()
                con.execute("SELECT count(*) FROM t").fetchone()
        else:
            con.execute("INSERT INTO t VALUES (1)")
            con.commit()
    con.close()


def _fork_and_write(path: str) -> int:
    """A child that writes one row; its wait status (SIGALRM after 10 s: it hung)."""
    pid = os.fork()
    if pid == 0:  # the child: one statement on the file the parent's thread is writing, then out
        signal.alarm(10)
        try:
            con = sqlite3.connect(path, timeout=30)
            con.execute("INSERT INTO t VALUES (2)")
            con.commit()
            os._exit(0)
        except BaseException:
            os._exit(3)
    return os.waitpid(pid, 0)[1]


def test_no_child_forked_beside_a_thread_inside_sqlite_hangs(tmp_path):
    path = str(tmp_path / "gate.db")
    con = sqlite3.connect(path)
    con.execute("PRAGMA journal_mode=WAL")
    con.execute("CREATE TABLE t (x)")
    con.commit()
    con.close()
    stop = threading.Event()
    t = threading.Thread(target=_hammer, args=(path, stop, True), daemon=True)
    t.start()
    try:
        time.sleep(0.1)
        statuses = [_fork_and_write(path) for _ in range(150)]
    finally:
        stop.set()
        t.join(10)
    # without the gate 14 of 100 children hung here (measured); with it, none may
    assert statuses.count(0) == 150, {s: statuses.count(s) for s in set(statuses)}
    con = sqlite3.connect(path)
    assert con.execute("SELECT count(*) FROM t WHERE x = 2").fetchone()[0] == 150


def test_a_fork_waits_for_the_thread_inside_and_a_thread_inside_may_fork_itself(tmp_path):
    left = threading.Event()
    entered = threading.Event()

    def inside_a_while():
        with forkgate.inside():
            entered.set()
            time.sleep(0.4)
            left.set()  # the last thing done inside: a fork that waited sees it

    t = threading.Thread(target=inside_a_while)
    t.start()
    entered.wait(5)
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.write(w, b"1" if left.is_set() else b"0")  # the parent's thread was done before this fork
        os._exit(0)
    os.waitpid(pid, 0)
    assert os.read(r, 1) == b"1" and forkgate.gate.waited_s >= 0.2
    t.join()
    with forkgate.inside():  # the forking thread's own use does not make it wait for itself
        pid = os.fork()
        if pid == 0:
            os._exit(0)
        assert os.waitpid(pid, 0)[1] == 0
    assert forkgate.gate.waited_s < 1.0
    os.close(r)
    os.close(w)
