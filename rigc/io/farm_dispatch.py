"""`--workers N`'s task book: which task each process runs, handed out over one pipe per
worker by a thread of the coordinating bake, and a dead worker's task handed out again.

Why one pipe per worker and no shared queue, counter or lock: a process killed (SIGKILL,
the out-of-memory killer) while holding a lock shared between processes leaves it held
for ever, so the others would hang, and a message it was writing to a shared queue is
left half written. A pipe has one writer at each end: a dead worker's pipe only ends
(EOF) after the messages it sent whole, and nothing the other processes use is left
locked. So the bake does not fail when a worker dies: the task that worker was running
goes back to the front of the book and another process (the bake itself included) runs
it; it writes the same bytes at the same place of the output (rigc.io.npz_stream), so the
result is the one-process bake's.

Messages, worker -> coordinator: ("claim",) when idle; ("progress", frames) within a
task; ("span", SpanDone) per finished span; ("done", index); ("error", exception).
Coordinator -> worker: (index, phase or None): run task `index` of the current phase (the
phase — job, tasks, pipelined — is sent once, with a worker's first task of it); None:
stop. A claim is answered when a task can start: the coordinator's simulation
releases the spans of a simulated phase one by one (`release`).
"""

from __future__ import annotations

import queue
import threading
from collections import deque
from multiprocessing import Pipe
from multiprocessing.connection import wait

POLL = 0.5  # seconds between checks that the workers live


class TaskBook:
    """The current phase's tasks, thread-safe: unclaimed ones (`pending`, in order; a dead
    worker's task back in front), the index below which tasks may start (`released`), and
    which task each worker runs."""

    def __init__(self):
        self.lock = threading.Lock()
        self.serial = 0  # the current phase's number (workers are sent each phase once)
        self.payload = None  # (job, tasks, pipelined) of the current phase
        self.pending: deque[int] = deque()
        self.released = 0
        self.running: dict[str, int] = {}  # worker name -> the task index it runs

    def start_phase(self, job, tasks: list, pipelined: bool) -> None:
        """A new phase: all its tasks pending; `pipelined` (a simulated phase): none released
        until the coordinator's simulation releases them."""
        with self.lock:
            self.serial += 1
            self.payload = (job, tasks, pipelined)
            self.pending = deque(range(len(tasks)))
            self.released = 0 if pipelined else len(tasks)
            self.running.clear()

    def release(self, count: int) -> None:
        with self.lock:
            self.released = max(self.released, count)

    def claim(self, worker: str | None = None) -> int | None:
        """The next task that may start, recorded as `worker`'s (None: the coordinator's, which
        cannot die under its own feet); None if there is none now."""
        with self.lock:
            if not self.pending or self.pending[0] >= self.released:
                return None
            index = self.pending.popleft()
            if worker is not None:
                self.running[worker] = index
            return index

    def finished(self, worker: str) -> None:
        with self.lock:
            self.running.pop(worker, None)

    def lost(self, worker: str) -> int | None:
        """A dead worker's task, back in front of the book (None if it ran none)."""
        with self.lock:
            index = self.running.pop(worker, None)
            if index is not None:
                self.pending.appendleft(index)
            return index


class Dispatcher:
    """The coordinator's thread serving the workers' pipes: it answers claims from the
    book, passes progress, spans, finished tasks and errors on as `events` (a queue.Queue
    the bake's own thread reads), and turns a dead worker into ("lost", name, exit code,
    task index or None, frames it had reported of that task)."""

    def __init__(self, book: TaskBook, workers: dict[str, tuple]):
        self.book = book
        self.workers = dict(workers)  # name -> (connection, process)
        self.events: queue.Queue = queue.Queue()
        self.asking: set[str] = set()  # workers waiting for a task
        self.sent: dict[str, int] = {}  # worker -> the phase serial it has
        self.reported: dict[str, int] = {}  # worker -> frames reported of its running task
        self.stopping = threading.Event()
        self._alarm, self._bell = Pipe(duplex=False)  # wake(): the book changed, or stop
        self.thread = threading.Thread(target=self._serve, name="rigc-bake-dispatch",
                                       daemon=True)

    def start(self) -> None:
        self.thread.start()

    def wake(self) -> None:
        """Answer waiting workers now: a phase started, spans were released."""
        self._bell.send_bytes(b"")

    def stop(self) -> None:
        """Stop serving, then tell every live worker to stop."""
        self.stopping.set()
        self.wake()
        if self.thread.is_alive():
            self.thread.join()
        for conn, _ in self.workers.values():
            try:
                conn.send(None)
            except OSError:  # it died meanwhile
                pass
        self._alarm.close()
        self._bell.close()

    def _serve(self) -> None:
        """The thread's loop; an exception of its own is handed to the bake as an error
        event (a silent end of this thread would leave the bake waiting for ever)."""
        try:
            self._serve_until_stopped()
        except BaseException as exc:
            self.events.put(("error", exc))

    def _serve_until_stopped(self) -> None:
        while not self.stopping.is_set() and self.workers:
            conns = {conn: name for name, (conn, _) in self.workers.items()}
            for conn in wait([*conns, self._alarm], timeout=POLL):
                if conn is self._alarm:
                    while self._alarm.poll(0):
                        self._alarm.recv_bytes()
                else:
                    self._read(conns[conn], conn)
            for name, (conn, proc) in list(self.workers.items()):
                if proc.exitcode is not None:
                    self._drain(name, conn)  # what it sent whole before it died counts
                    self._bury(name, proc.exitcode)
            self._answer()

    def _read(self, name: str, conn) -> None:
        try:
            message = conn.recv()
        except (EOFError, OSError):  # its end closed: it died (its exit code follows)
            proc = self.workers[name][1]
            proc.join(timeout=5)
            self._bury(name, proc.exitcode)
            return
        kind = message[0]
        if kind == "claim":
            self.asking.add(name)
        elif kind == "progress":
            self.reported[name] = self.reported.get(name, 0) + message[1]
            self.events.put(message[1])
        elif kind == "span":
            self.events.put(message[1])
        elif kind == "done":
            self.book.finished(name)
            self.reported.pop(name, None)
            self.events.put(("done", message[1]))
        else:  # ("error", exception): the bake re-raises it
            self.events.put(message)

    def _drain(self, name: str, conn) -> None:
        while name in self.workers:
            try:
                if not conn.poll(0):
                    return
            except OSError:
                return
            self._read(name, conn)

    def _bury(self, name: str, exit_code: int | None) -> None:
        if name not in self.workers:
            return
        conn, _ = self.workers.pop(name)
        conn.close()
        self.asking.discard(name)
        index = self.book.lost(name)
        self.events.put(("lost", name, exit_code, index, self.reported.pop(name, 0)))

    def _answer(self) -> None:
        for name in sorted(self.asking):
            index = self.book.claim(name)
            if index is None:
                return
            conn, _ = self.workers[name]
            serial, payload = self.book.serial, self.book.payload
            try:
                conn.send((index, payload if self.sent.get(name) != serial else None))
            except OSError:  # it died: its exit code is noticed next round
                self.book.lost(name)
                continue
            self.sent[name] = serial
            self.asking.discard(name)
