"""Ctrl-C, SIGTERM and SIGHUP stop a run at a step boundary (spgfem.interrupts).

The signals are real (``os.kill`` of this process), mostly sent from inside a provider's
``add_forces``, i.e. in the middle of a step, where Python's default SIGINT handler raised
KeyboardInterrupt with the step half applied."""
import json
import os
import signal
import threading

import numpy as np
import pytest

from spgfem.integrator import Simulation, new_state
from spgfem.errors import SimulationError
from spgfem.interrupts import DeferredInterrupts, Interrupted, raise_interrupted
from spgfem.providers import FixedComponents, ForceProvider
from spgfem.shear import ShearConfig

pytestmark = pytest.mark.skipif(os.name != "posix", reason="os.kill of SIGTERM terminates at once off POSIX")
SIGNALS = [signal.SIGINT, signal.SIGTERM, signal.SIGHUP]


@pytest.fixture(autouse=True)
def known_handlers():
    """Known handlers for the duration of a test, whatever the harness set (a test runner started in
    the background by a non-interactive shell ignores SIGINT, nohup SIGHUP): Python's default for
    SIGINT and the command line's raise_interrupted for the others, so that a broken deferral raises
    in the middle of a step and fails the test instead of killing the test process."""
    before = {s: signal.getsignal(s) for s in SIGNALS}
    for sig in SIGNALS:
        signal.signal(sig, signal.default_int_handler if sig == signal.SIGINT else raise_interrupted)
    yield
    for sig, h in before.items():
        if h is not None:   # None: set from C, cannot be put back from Python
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


@pytest.mark.parametrize("signame", ["SIGINT", "SIGTERM", "SIGHUP"])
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


def test_handlers_are_restored_and_ignored_and_users_handlers_stay():
    signal.signal(signal.SIGTERM, signal.SIG_IGN)       # as for a job whose parent ignores it
    users = []
    signal.signal(signal.SIGHUP, lambda signum, frame: users.append(signum))   # e.g. a requeue hook
    with DeferredInterrupts() as d:
        assert d.active and signal.getsignal(signal.SIGINT) is not signal.default_int_handler
        os.kill(os.getpid(), signal.SIGTERM)              # ignored: nothing pending, process alive
        os.kill(os.getpid(), signal.SIGHUP)               # the user's handler runs, nothing pending
        assert d.pending is None and users == [signal.SIGHUP]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_IGN


def test_the_default_action_is_taken_over_and_restored():
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    with pytest.raises(Interrupted, match="SIGTERM"):   # raised when the block ends, not killed
        with DeferredInterrupts():
            os.kill(os.getpid(), signal.SIGTERM)
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


def test_an_interrupted_exception_survives_pickling():
    import pickle

    e = pickle.loads(pickle.dumps(Interrupted(signal.SIGTERM)))
    assert (e.signum, e.exit_code, str(e)) == (signal.SIGTERM, 143, "interrupted by SIGTERM")


def test_a_signal_during_a_failing_step_is_attached_to_the_error():
    """The run fails in the step the signal came in (its last good state being saved): the error
    is raised, not replaced, and carries the signal for the command line's exit code."""
    from spgfem.interrupts import interrupt_signal_of

    class FailsAfterSignal(ForceProvider):
        name = "fails_after_signal"

        def add_forces(self, st, f):
            if st.step == 5:
                os.kill(os.getpid(), signal.SIGTERM)
                raise SimulationError("node through the tool", step=st.step, entity="node", index=0,
                                      quantity="penetration")

    sim = _chain_sim([FailsAfterSignal()])
    with pytest.raises(SimulationError) as info:
        sim.run(n_steps=20)
    assert interrupt_signal_of(info.value) == signal.SIGTERM and sim.state.step == 5


def test_a_signal_in_the_first_callback_stops_before_the_first_step():
    sim = _chain_sim()
    calls = []

    def callback(s):
        calls.append(s.state.step)
        if s.state.step == 0:
            os.kill(os.getpid(), signal.SIGTERM)

    with pytest.raises(Interrupted):
        sim.run(n_steps=10, callback=callback, callback_interval=0.05)
    assert sim.state.step == 0 and calls == [0] and sim._run_t0 is None


def test_a_second_signal_ends_the_process_at_once(tmp_path):
    """The way out of a step that takes long (the first one compiles its kernels): Ctrl-C twice."""
    import subprocess
    import sys

    script = tmp_path / "twice.py"
    script.write_text(
        "import os, signal, time\n"
        "from spgfem.interrupts import DeferredInterrupts\n"
        "signal.signal(signal.SIGINT, signal.default_int_handler)\n"
        "with DeferredInterrupts():\n"
        "    os.kill(os.getpid(), signal.SIGINT)\n"
        "    print('held', flush=True)\n"
        "    os.kill(os.getpid(), signal.SIGINT)\n"
        "    time.sleep(5)\n"
        "    print('not reached', flush=True)\n")
    r = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120)
    assert r.returncode == -signal.SIGINT and r.stdout.split() == ["held"], (r.returncode, r.stdout, r.stderr)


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
        force rows up to 1.3 % off the uninterrupted run's, from a checkpoint a step short."""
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

    def failed_while_signalled(*a, **kw):
        exc = SimulationError("non-finite force", step=7, entity="node", index=3, quantity="force[x]")
        exc.interrupt_signum = signal.SIGTERM
        raise exc

    monkeypatch.setattr(spgfem.shear, "run", failed_while_signalled)
    assert main(["shear", "--site", "soil-only", "--resolution", "tiny", "--out", str(tmp_path)]) == 143
    assert "run failed: non-finite force" in capsys.readouterr().err


def test_a_calibration_point_failed_while_signalled_stops_the_study():
    """A point whose run failed while a SIGTERM was held is not recorded as failed and passed over:
    the study stops (and reruns the point on resume), as for a plain interrupt."""
    from spgfem.calibrate.run import evaluate

    def runner(values):
        exc = SimulationError("non-finite force", step=3, entity="node", index=1, quantity="force[z]")
        exc.interrupt_signum = signal.SIGTERM
        raise exc

    with pytest.raises(Interrupted) as info:
        evaluate(runner, {"COH": 1.0}, ["max_force_N"])
    assert info.value.signum == signal.SIGTERM

    def plain_failure(values):
        raise SimulationError("non-finite force", step=3, entity="node", index=1, quantity="force[z]")

    assert evaluate(plain_failure, {"COH": 1.0}, ["max_force_N"])["status"] == "failed"   # recorded, goes on
