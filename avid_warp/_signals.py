"""Ctrl-C (SIGINT) held back while a sample is written or a piece of state is advanced, so files are
never cut mid-write and the state is never left half-updated by the threads of a CPU launch."""

import contextlib
import signal
import threading


@contextlib.contextmanager
def deferred_interrupt():
    """Within the block, SIGINT only sets a flag; at its end a pending one raises KeyboardInterrupt.

    The process's own choice is kept: where SIGINT is ignored (SIG_IGN) it stays ignored, and where the
    handler was installed outside Python (``signal.getsignal`` gives None) it is left alone. Outside the
    main thread signals cannot be handled, so the block runs as it is.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.getsignal(signal.SIGINT)
    if previous is None or previous is signal.SIG_IGN:
        yield
        return
    caught = []
    signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if caught:
        raise KeyboardInterrupt
