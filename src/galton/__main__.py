"""``galton`` and ``python -m galton``: the command, with a Ctrl-C during start-up (while
the libraries load) answered on one line like one at any later moment."""

import _thread
import gc
import os
import signal
import sys

#: Exit status of a command stopped by Ctrl-C (128 + SIGINT, as shells report it).
INTERRUPTED = 130


#: Holds True once a Ctrl-C has arrived.
_interrupted = []


def _on_sigint(signum, frame):
    """SIGINT's handler: Python's own (a KeyboardInterrupt), remembering that it came."""
    _interrupted.append(True)
    signal.default_int_handler(signum, frame)


def _deliver_keyboard_interrupts(unraisable):
    """``sys.unraisablehook``: a Ctrl-C that lands in a callback Python cannot raise from
    (importlib's module-lock cleanup, while a module loads) would be printed with a
    traceback and then lost, and the command would run on; hand it to the main thread.
    After a Ctrl-C, an object it cut short while being made may fail as it is freed (an
    asyncio event loop interrupted in its ``__init__`` has no table of signal handlers to
    close): that is said by the command's one line, not by a traceback."""
    if isinstance(unraisable.exc_value, KeyboardInterrupt):
        _thread.interrupt_main()
    elif not _interrupted:
        sys.__unraisablehook__(unraisable)


def main(argv=None):
    """Run the ``galton`` command (see :func:`galton.cli.main`), then end the process with its
    exit status."""
    sys.unraisablehook = _deliver_keyboard_interrupts
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:  # not where it is ignored
        signal.signal(signal.SIGINT, _on_sigint)
    # The libraries' imports make a million objects that live as long as the process: with
    # Python's default threshold (a collection every 700 new objects) the collector went
    # through them again and again: 0.33 s of `galton map`'s 3.3 s here and 0.47 s of `galton
    # run`'s; every 10 000, 0.12 and 0.16 s.
    gc.set_threshold(10_000, 10, 10)
    # OpenBLAS's threads spin between calls on the cores the kernels use, for matrices of a
    # few hundred numbers at most here; one thread, as Dask's nanny gives its workers.
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    # The runs' large arrays (a batch's histories, the lag functions: 100-250 MB) are
    # written once and soon freed. NumPy asks the kernel to back them with huge pages; where
    # its policy for such requests is to compact memory first (THP defrag "madvise", many
    # distributions' default), each first touch waits on that: here it never yields a huge
    # page, and a 108 MB array took 0.24 s to fill against 0.04 s, the lag functions of
    # 1500 drops 1.9 s against 1.3 s. Set NUMPY_MADVISE_HUGEPAGE=1 to ask for them.
    os.environ.setdefault("NUMPY_MADVISE_HUGEPAGE", "0")
    try:
        from .cli import main as command
    except BaseException as exc:
        from .errors import cut_short_by_ctrl_c

        if not cut_short_by_ctrl_c(exc):
            raise
        sys.stderr.write("galton: interrupted while starting; nothing was written\n")
        return INTERRUPTED
    status = command(argv)
    # The outcome is written and said: a Ctrl-C while the interpreter shuts its library
    # threads down would only print a traceback from inside them.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # Every finished drop and file is on disk (atomic writes, batches flagged once stored),
    # so leave as a kill would, which the stores are made to survive: after an interrupt,
    # Zarr's event-loop thread may still hold the interrupted read or write, which the
    # interpreter's shutdown would only turn into tracebacks; after a run, that shutdown
    # (Zarr's loop, Numba's and Dask's thread pools) took 0.7 s of the user's wait here.
    # A profiler or a coverage tracer writes its report at the interpreter's exit: let it.
    if status != INTERRUPTED and (sys.getprofile() is not None or sys.gettrace() is not None):
        return status
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status)


if __name__ == "__main__":
    sys.exit(main())
