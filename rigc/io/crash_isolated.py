"""Reading an untrusted binary file in a forked child, so that a crash in a C++ reader is
a located error instead of the end of rigc.

Why: USD's crate (.usdc) reader can crash the process on a damaged file: fuzzing `rigc
import` of an exported .usdc (byte flips, cuts, zeroed runs) gave a segmentation fault
inside `Get()` of a damaged jointWeights array about once in 150 files, after which no
Python code runs. Here the reading runs in a child forked for it; the parent receives its
result or its exception (pickled through a pipe), and a child that dies by a signal
becomes a SpecError naming the file: nothing was written, since the readers write their
files only once everything is read.

Where fork is not available (not Linux or macOS), or unsafe because this process already
runs threads, the reading runs in this process, as it did before.
"""

from __future__ import annotations

import multiprocessing
import signal
import threading
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from rigc.errors import Mark, SpecError

T = TypeVar("T")


def read_isolated(path: Path, what: str, read: Callable[..., T], *args) -> T:
    """`read(*args)` in a forked child: its return value, or the exception it raised
    (re-raised here). `what` names the format for the error of a child that crashes."""
    if "fork" not in multiprocessing.get_all_start_methods() or threading.active_count() > 1:
        return read(*args)
    context = multiprocessing.get_context("fork")
    receive, send = context.Pipe(duplex=False)
    child = context.Process(target=_child, args=(send, read, args), daemon=True)
    child.start()
    send.close()
    try:
        outcome = receive.recv()
    except EOFError:  # the child died before it could answer
        outcome = None
    finally:
        receive.close()
        child.join()
    if outcome is None:
        code = child.exitcode
        how = (f"signal {signal.Signals(-code).name}" if code is not None and code < 0
               else f"exit status {code}")
        raise SpecError(f"'{path}' is not a readable {what} file: the {what} library crashed "
                        f"reading it ({how}), so it is damaged; nothing was written",
                        Mark(str(path)))
    ok, value = outcome
    if not ok:
        raise value
    return value


def _child(send, read: Callable, args: tuple) -> None:
    """The forked child: send (True, result) or (False, exception)."""
    try:
        outcome = (True, read(*args))
    except BaseException as exc:  # handed to the parent, which raises it
        outcome = (False, exc)
    send.send(outcome)
    send.close()
