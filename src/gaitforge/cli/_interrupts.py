"""A Ctrl-C that Python code called from inside CasADi dropped, delivered again."""

from __future__ import annotations

import contextlib
import os
import signal
import threading

_INTERRUPTING = (int(signal.SIGINT), int(signal.SIGTERM))


@contextlib.contextmanager
def redelivered_interrupts(period: float = 0.25):
    """Within this context, after a SIGINT or SIGTERM, send SIGINT again every ``period`` s
    until the context ends.

    CasADi's SWIG wrappers call back into Python to convert their arguments
    (``casadi.DM_from_array`` when a NumPy number meets a symbolic expression); a
    KeyboardInterrupt raised there is taken for a failed conversion and dropped, and the run
    would go on to its end (``gaitforge stability --controller`` interrupted while it builds its
    sensitivity equations ran 25 s more and exited 0). Python writes the number of every signal
    it catches to a wakeup file descriptor (:func:`signal.set_wakeup_fd`) whatever handler then
    runs, so a watcher thread learns of the signal without replacing a handler
    (:func:`gaitforge.walking.collocate.interrupt_guard` still installs its own) and re-sends it
    until the interrupt has ended the run, which leaves this context. Off the main thread
    nothing is installed.

    Yields a :class:`threading.Event` the watcher sets once it has seen such a signal: an
    extension that swallowed the KeyboardInterrupt and reported a failure of its own instead
    (NumPy's ``PyCapsule_Import could not import module "datetime"`` when the signal lands while
    it imports) can so still be recognised as interrupted (:func:`seen_within`).
    """
    signalled = threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield signalled
        return
    read_fd, write_fd = os.pipe()
    os.set_blocking(write_fd, False)
    previous = signal.set_wakeup_fd(write_fd, warn_on_full_buffer=False)
    done = threading.Event()
    watcher = threading.Thread(target=_watch, args=(read_fd, done, signalled, period), daemon=True,
                               name="gaitforge-interrupts")
    watcher.start()
    try:
        yield signalled
    finally:
        done.set()
        signal.set_wakeup_fd(previous)
        os.write(write_fd, b"\0")  # wakes a watcher still waiting for a signal
        watcher.join(2 * period + 1.0)
        os.close(write_fd)
        os.close(read_fd)


def seen_within(signalled: threading.Event, wait: float = 0.2) -> bool:
    """Whether an interrupting signal arrived, waiting up to ``wait`` s for the watcher.

    Python writes the signal's byte at once, from its C handler, but the watcher thread needs
    the interpreter lock to read it: the wait releases the lock to it.
    """
    return signalled.wait(wait)


def _watch(read_fd: int, done: threading.Event, signalled: threading.Event,
           period: float) -> None:
    """The watcher: wait for an interrupting signal's byte, then re-send SIGINT every ``period``
    s until ``done``."""
    while not done.is_set():
        data = os.read(read_fd, 64)
        if done.is_set():
            return
        if any(b in _INTERRUPTING for b in data):
            signalled.set()
            while not done.wait(period):
                os.kill(os.getpid(), signal.SIGINT)
            return
