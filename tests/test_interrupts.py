"""Ctrl-C, SIGTERM and SIGHUP stop a run at a step boundary (spgfem.interrupts).

The signals are real (``os.kill`` of this process), sent from inside a provider's ``add_forces``,
i.e. in the middle of a step, where Python's default SIGINT handler would raise KeyboardInterrupt
with the step half applied."""
import json
import os
import signal
import threading

import numpy as np
import pytest

from spgfem.integrator import Simulation, new_state
from spgfem.interrupts import DeferredInterrupts, Interrupted
from spgfem.providers import FixedComponents, ForceProvider
from spgfem.shear import ShearConfig

POSIX = hasattr(signal, "SIGHUP")


@pytest.fixture(autouse=True)
def default_handlers():
    """Python's default handlers for the duration of a test, whatever the harness set (a test
    runner started in the background by a non-interactive shell ignores SIGINT, nohup SIGHUP)."""
    sigs = [signal.SIGINT, signal.SIGTERM] + ([signal.SIGHUP] if POSIX else [])
    before = {s: signal.getsignal(s) for s in sigs}
    for sig in sigs:
        signal.signal(sig, signal.default_int_handler if sig == signal.SIGINT else signal.SIG_DFL)
    yield
    for sig, h in before.items():
        signal.signal(sig, h)


class Springs(ForceProvider):
    """Springs of stiffness k (N/m) between consecutive nodes along x, 1 kg per node."""

    name = "springs"

    def __init__(self, n, k):
        self.i, self.j, self.k = np.arange(n - 1), np.arange(1, n), k

    def add_mass(self, mass):
        mass += 1.0

    def stable_dt(self, st):
        return 1.0 / np.sqrt(self.k)

    def add_forces(self, st, f):
        d = st.u[self.j] - st.u[self.i]
        np.add.at(f, self.i, self.k * d)
        np.add.at(f, self.j, -self.k * d)


class SignalMidStep(ForceProvider):
    """A provider that sends ``signum`` to this process from inside the force evaluation of step
    ``at`` (and records whether the rest of that step's force evaluation still ran)."""

    name = "signal_mid_step"

    def __init__(self, signum, at):
        self.signum, self.at = signum, at
        self.after_kill = []

    def add_forces(self, st, f):
        if st.step == self.at:
            os.kill(os.getpid(), self.signum)
            self.after_kill.append(st.step)   # the default SIGINT handler raises before this line


def _chain_sim(extra=()):
    n = 12
    X = np.column_stack([np.arange(n, dtype=float), np.zeros(n), np.zeros(n)])
    st = new_state(X)
    st.v[-1, 0] = 1.0
    return Simulation(st, [Springs(n, 100.0), *extra], [FixedComponents(np.array([0]))], dt=0.01)


def test_default_sigint_handler_breaks_a_step_without_the_deferral():
    """The fault the module fixes, shown with Python's own handler: the KeyboardInterrupt arrives
    inside the provider, before the step's velocities and positions are updated."""
    sim = _chain_sim([SignalMidStep(signal.SIGINT, at=40)])
    with pytest.raises(KeyboardInterrupt):
        for _ in range(100):
            sim.step()
    assert sim.state.step == 40 and sim.providers[1].after_kill == []


@pytest.mark.parametrize("signame", ["SIGINT", "SIGTERM"] + (["SIGHUP"] if POSIX else []))
def test_a_signal_mid_step_stops_the_run_after_that_step_and_it_continues_identically(signame):
    signum = getattr(signal, signame)
    ref = _chain_sim()
    ref.run(n_steps=100)
    sim = _chain_sim([SignalMidStep(signum, at=40)])
    calls = []
    with pytest.raises(Interrupted) as info:
        sim.run(n_steps=100, callback=lambda s: calls.append(s.state.step), callback_interval=0.25)
    assert info.value.signum == signum and info.value.exit_code == 128 + signum
    assert isinstance(info.value, KeyboardInterrupt)
    assert sim.state.step == 41 and sim.providers[1].after_kill == [40]   # the step in progress completed
    assert calls[-1] == 41                                                  # partial output at that step
    sim.run(n_steps=59)
    assert np.array_equal(sim.state.u, ref.state.u) and np.array_equal(sim.state.v, ref.state.v)
    assert sim.energies.internal == ref.energies.internal


def test_handlers_are_restored_and_ignored_signals_stay_ignored():
    signal.signal(signal.SIGTERM, signal.SIG_IGN)       # as for a job whose parent ignores it
    with DeferredInterrupts() as d:
        assert d.active and signal.getsignal(signal.SIGTERM) is signal.SIG_IGN
        assert signal.getsignal(signal.SIGINT) is not signal.default_int_handler
        os.kill(os.getpid(), signal.SIGTERM)              # ignored: nothing pending, process alive
        assert d.pending is None
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_IGN


def test_a_signal_after_the_last_step_is_raised_when_the_block_ends():
    with pytest.raises(Interrupted, match="SIGTERM"):
        with DeferredInterrupts():
            os.kill(os.getpid(), signal.SIGTERM)
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


def test_nothing_is_installed_outside_the_main_thread():
    seen = {}

    def worker():
        with DeferredInterrupts() as d:
            seen["active"] = d.active

    t = threading.Thread(target=worker)
    t.start()
    t.join()
    assert seen == {"active": False}


def test_shear_sigterm_mid_step_checkpoints_a_whole_step_and_resumes_identically(tmp_path, monkeypatch):
    """``kill`` of a shear run: the outputs end on the step the signal arrived in (status
    'interrupted', a checkpoint), and the resumed run writes the rows of an uninterrupted one."""
    from spgfem import integrator
    from spgfem.output import read_history
    from spgfem.shear import run

    def tiny(**kw):   # the soil-only test case of test_shear.py at 0.5 m/s over 20 mm
        return ShearConfig(site="soil-only", resolution="tiny", speed=0.5, stroke=0.02, output_every=0.005,
                           checkpoint_every=0.01, mesh_cache=str(tmp_path / "meshes"), vtu=False, **kw)

    full = run(tiny(), tmp_path / "full", progress=False)
    at = full["steps"] // 2
    step = integrator.Simulation.step

    def step_with_signal(sim):
        """SIGTERM from the last provider's force evaluation of step ``at``: the soil has already
        updated its stresses. Sent as SIGINT to the code before spgfem.interrupts, this resumed to
        force rows 1.3 % and energy rows 11 % off the uninterrupted run's."""
        if sim.state.step != at:
            return step(sim)
        last = sim.providers[-1]
        own = last.add_forces

        def add_forces(st, f):
            os.kill(os.getpid(), signal.SIGTERM)
            own(st, f)

        last.add_forces = add_forces
        try:
            step(sim)
        finally:
            del last.add_forces

    monkeypatch.setattr(integrator.Simulation, "step", step_with_signal)
    with pytest.raises(Interrupted):
        run(tiny(), tmp_path / "split", progress=False)
    monkeypatch.setattr(integrator.Simulation, "step", step)
    s = json.loads((tmp_path / "split" / "summary.json").read_text())
    assert s["status"] == "interrupted" and s["steps"] == at + 1
    assert (tmp_path / "split" / "checkpoint.npz").is_file()
    run(tiny(), None, resume=tmp_path / "split", progress=False)
    for name, t in (("force_displacement.csv", "time_s"), ("energies.csv", "time")):
        a, b = (read_history(tmp_path / d / name) for d in ("full", "split"))
        assert a[t].size > 4 and np.array_equal(a[t], b[t]), name
        for k in a:
            assert np.allclose(a[k], b[k], rtol=1e-9, atol=1e-12, equal_nan=True), (name, k)


def test_the_cli_exits_with_128_plus_the_signal_number(monkeypatch, capsys, tmp_path):
    """``spgfem shear`` stopped by SIGTERM exits 143 and says by which signal (Ctrl-C: 130)."""
    import spgfem.shear
    from spgfem.cli import main

    for signum, code in ((signal.SIGTERM, 143), (signal.SIGINT, 130)):
        def stopped(*a, signum=signum, **kw):
            raise Interrupted(signum)

        monkeypatch.setattr(spgfem.shear, "run", stopped)
        assert main(["shear", "--site", "soil-only", "--resolution", "tiny", "--out", str(tmp_path)]) == code
        assert f"interrupted ({signal.Signals(signum).name})" in capsys.readouterr().err
