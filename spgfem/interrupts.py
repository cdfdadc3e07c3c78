"""Interrupts that land between time steps: Ctrl-C (SIGINT), SIGTERM and SIGHUP.

Python's own SIGINT handler raises ``KeyboardInterrupt`` at whatever bytecode runs when the
signal arrives. Inside :meth:`spgfem.integrator.Simulation.step` that is a half-applied step: some
providers have updated their stresses and history variables, the velocities may be new and the
positions old. The checkpoint a driver writes on Ctrl-C would then hold a state that no run passes
through, and ``--resume`` would not continue to the results of an uninterrupted run (measured on the
tiny soil-only shear case: force rows 1.3 % off). SIGTERM (``kill``, a batch scheduler's time limit,
``docker stop``) and SIGHUP (a closed terminal) kill the process by default, without any output.

* While :meth:`Simulation.run` advances, :class:`DeferredInterrupts` replaces the handlers of these
  signals by one that only records the signal. The run finishes the step in progress (and its output
  callback) and then raises :class:`Interrupted`, a ``KeyboardInterrupt``, so that every driver's
  Ctrl-C path (partial outputs, a checkpoint, summary status ``"interrupted"``) handles all three.
* A second signal while one is held ends the process at once, by that signal's default action (no
  outputs beyond the last periodic checkpoint): the way out of a first step that is still compiling
  its kernels, or of a slow output callback.
* Outside the time loop the command line (:func:`spgfem.cli.main`) makes SIGTERM and SIGHUP raise
  :class:`Interrupted` at once, as Python does for SIGINT (:func:`install_immediate_handlers`), so
  the drivers' ``except KeyboardInterrupt`` paths run for them too.
* Only Python's defaults (``default_int_handler``, ``SIG_DFL``) and :func:`raise_interrupted` are
  taken over. Signals set to be ignored (``nohup`` for SIGHUP; SIGINT of a job started in the
  background by a non-interactive shell) stay ignored, a handler of the user's (a scheduler's
  requeue hook, a notebook's) stays in place, and nothing is installed outside the main thread (where
  Python cannot set handlers, e.g. a Dask worker thread).
* A signal held when the run ends by another exception (e.g. a :class:`spgfem.errors.SimulationError`
  whose last good state is being saved) is not raised in its place; it is attached to that exception
  as ``interrupt_signum`` (:func:`interrupt_signal_of`), which the command line and the calibration
  runner honour.
"""
from __future__ import annotations

import os
import signal
import threading

DEFERRED_SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name))
"""The signals :class:`DeferredInterrupts` holds until the end of a step (SIGHUP where the OS has it)."""


class Interrupted(KeyboardInterrupt):
    """A run stopped by the signal ``signum``; ``exit_code`` is the shell's convention for a process
    ended by that signal, 128 + signum (130 for Ctrl-C, 143 for SIGTERM, 129 for SIGHUP)."""

    def __init__(self, signum: int):
        super().__init__(int(signum))

    @property
    def signum(self) -> int:
        return int(self.args[0])

    @property
    def signal_name(self) -> str:
        return signal.Signals(self.signum).name

    @property
    def exit_code(self) -> int:
        return 128 + self.signum

    def __str__(self) -> str:
        return f"interrupted by {self.signal_name}"


def raise_interrupted(signum, frame) -> None:
    """Signal handler: raise :class:`Interrupted` now (what ``default_int_handler`` does for SIGINT)."""
    raise Interrupted(signum)


def install_immediate_handlers() -> None:
    """Make SIGTERM and SIGHUP raise :class:`Interrupted` where they would kill the process
    (handler ``SIG_DFL``), in the main thread; ignored and user-set handlers are left alone."""
    if threading.current_thread() is not threading.main_thread():
        return
    for sig in DEFERRED_SIGNALS:
        if sig != signal.SIGINT and signal.getsignal(sig) is signal.SIG_DFL:
            signal.signal(sig, raise_interrupted)


def interrupt_signal_of(exc: BaseException) -> int | None:
    """The signal an exception stands for: an :class:`Interrupted`'s, or one that arrived while the
    run that raised ``exc`` was ending (``exc.interrupt_signum``); None otherwise."""
    if isinstance(exc, Interrupted):
        return exc.signum
    return getattr(exc, "interrupt_signum", None)


_TAKEN_OVER = (signal.default_int_handler, signal.SIG_DFL, raise_interrupted)


class DeferredInterrupts:
    """Context manager: inside it SIGINT, SIGTERM and SIGHUP only set :attr:`pending`;
    :meth:`raise_pending` raises :class:`Interrupted` for the first signal received, and a second
    one ends the process by its default action. On exit the previous handlers are restored; a signal
    still pending is raised if the block ended normally, and attached to the exception
    (``interrupt_signum``) if it did not."""

    def __init__(self, signals: tuple = DEFERRED_SIGNALS):
        self.signals = tuple(signals)
        self.pending: int | None = None
        self._previous: dict[int, object] = {}

    def _record(self, signum, frame) -> None:
        if self.pending is None:
            self.pending = int(signum)
            return
        signal.signal(signum, signal.SIG_DFL)   # the second one: stop now
        os.kill(os.getpid(), signum)

    @property
    def active(self) -> bool:
        """Whether this context holds any signal (not outside the main thread, not ignored ones)."""
        return bool(self._previous)

    def __enter__(self) -> "DeferredInterrupts":
        if threading.current_thread() is not threading.main_thread():
            return self
        for sig in self.signals:
            prev = signal.getsignal(sig)
            if any(prev is h for h in _TAKEN_OVER):
                signal.signal(sig, self._record)
                self._previous[sig] = prev
        return self

    def raise_pending(self) -> None:
        """Raise :class:`Interrupted` if a signal arrived since the context was entered."""
        if self.pending is not None:
            sig, self.pending = self.pending, None
            raise Interrupted(sig)

    def __exit__(self, exc_type, exc, tb) -> bool:
        held = set(self._previous)
        block = hasattr(signal, "pthread_sigmask") and bool(held)
        if block:   # no signal between two restores, which would leave the others on _record
            signal.pthread_sigmask(signal.SIG_BLOCK, held)
        try:
            for sig, prev in self._previous.items():
                signal.signal(sig, prev)
            self._previous.clear()
        finally:
            if block:   # one that came meanwhile goes to the restored handler
                signal.pthread_sigmask(signal.SIG_UNBLOCK, held)
        if self.pending is not None and exc is not None and interrupt_signal_of(exc) is None:
            try:
                exc.interrupt_signum = self.pending
                exc.add_note(f"{signal.Signals(self.pending).name} arrived while the run ended by this error")
            except AttributeError:   # an exception type without a __dict__: nothing to attach to
                pass
            self.pending = None
        if exc_type is None:
            self.raise_pending()
        return False
