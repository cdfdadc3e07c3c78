"""Interrupts that land between time steps: Ctrl-C (SIGINT), SIGTERM and SIGHUP.

Python's own SIGINT handler raises ``KeyboardInterrupt`` at whatever bytecode runs when the
signal arrives. Inside :meth:`spgfem.integrator.Simulation.step` that is a half-applied step: some
providers have updated their stresses and history variables, the velocities may be new and the
positions old. The checkpoint a driver writes on Ctrl-C would then hold a state that no run passes
through, and ``--resume`` would not continue to the results of an uninterrupted run. SIGTERM (``kill``,
a batch scheduler's time limit, ``docker stop``) and SIGHUP (a closed terminal) kill the process by
default, so a run ended that way lost everything since its last periodic checkpoint.

While :meth:`Simulation.run` advances, :class:`DeferredInterrupts` replaces the handlers of these
signals by one that only records the signal. The run finishes the step in progress (and its output
callback) and then raises :class:`Interrupted`, a ``KeyboardInterrupt``, so that every driver's
Ctrl-C path (partial outputs, a checkpoint, summary status ``"interrupted"``) handles all three.
Signals set to be ignored (``nohup`` for SIGHUP; SIGINT of a job started in the background by a
non-interactive shell) stay ignored, and nothing is installed outside the main thread (where Python
cannot set handlers, e.g. a Dask worker thread). A step is at most a few seconds of numba kernels,
which no Python handler could interrupt anyway; a run that must stop at once takes SIGKILL.
"""
from __future__ import annotations

import signal
import threading

DEFERRED_SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name))
"""The signals :class:`DeferredInterrupts` holds until the end of a step (SIGHUP where the OS has it)."""


class Interrupted(KeyboardInterrupt):
    """A run stopped at a step boundary by the signal ``signum``; ``exit_code`` is the shell's
    convention for a process ended by that signal, 128 + signum (130 for Ctrl-C, 143 for SIGTERM)."""

    def __init__(self, signum: int):
        self.signum = int(signum)
        self.signal_name = signal.Signals(self.signum).name
        self.exit_code = 128 + self.signum
        super().__init__(f"interrupted by {self.signal_name}")


class DeferredInterrupts:
    """Context manager: inside it SIGINT, SIGTERM and SIGHUP only set :attr:`pending`;
    :meth:`raise_pending` raises :class:`Interrupted` for the first signal received. On exit the
    previous handlers are restored, and a signal still pending is raised if the block ended normally
    (so that a signal during the last callback of a run is not lost)."""

    def __init__(self, signals: tuple = DEFERRED_SIGNALS):
        self.signals = tuple(signals)
        self.pending: int | None = None
        self._previous: dict[int, object] = {}

    def _record(self, signum, frame) -> None:
        if self.pending is None:
            self.pending = int(signum)

    @property
    def active(self) -> bool:
        """Whether this context holds any signal (not outside the main thread, not ignored ones)."""
        return bool(self._previous)

    def __enter__(self) -> "DeferredInterrupts":
        if threading.current_thread() is not threading.main_thread():
            return self
        for sig in self.signals:
            prev = signal.getsignal(sig)
            if prev is signal.SIG_IGN or prev is None:   # ignored on purpose, or a handler not set from Python
                continue
            signal.signal(sig, self._record)
            self._previous[sig] = prev
        return self

    def raise_pending(self) -> None:
        """Raise :class:`Interrupted` if a signal arrived since the context was entered."""
        if self.pending is not None:
            sig, self.pending = self.pending, None
            raise Interrupted(sig)

    def __exit__(self, exc_type, exc, tb) -> bool:
        for sig, prev in self._previous.items():
            signal.signal(sig, prev)
        self._previous.clear()
        if exc_type is None:
            self.raise_pending()
        return False
