"""Calibration on a Dask LocalCluster (2 worker processes): end-to-end recovery of c and φ of
``mohr_coulomb`` through the material-point driver, failures on workers, and resume after a kill.

Worker processes inherit this process's ``sys.path`` (which holds this tests directory), so the
helper runner functions below are importable there as ``test_calibrate_dask``.
"""
import json
import math
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from spgfem.calibrate.run import ResultsTable, point_id, run_points
from spgfem.calibrate.runners import PythonRunner

ROOT = Path(__file__).resolve().parents[1]
HERE = Path(__file__).resolve().parent


@pytest.fixture(scope="module")
def client():
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=None, silence_logs=40)
    cl = distributed.Client(cluster, set_as_default=False)
    yield cl
    cl.close()
    cluster.close()


def counting_model(values):
    """Closed-form Mohr–Coulomb strengths; logs each call (one JSON line) to $SPGFEM_CALIB_LOG."""
    import time

    from spgfem.calibrate.analytic import mohr_coulomb_strength

    log = os.environ.get("SPGFEM_CALIB_LOG")
    if log:
        with open(log, "a") as fh:
            fh.write(json.dumps(values) + "\n")
    time.sleep(0.05)
    return mohr_coulomb_strength(values)


def dying_model(values):
    """Kills its worker process for φ > 0.6 (a simulation that segfaults)."""
    if values["card.PHI"] > 0.6:
        os._exit(17)
    from spgfem.calibrate.analytic import mohr_coulomb_strength

    return mohr_coulomb_strength(values)


def test_material_point_study_recovers_c_phi_on_local_cluster(client, tmp_path):
    pytest.importorskip("materials.point_driver")
    import materials

    if "mohr_coulomb" not in materials.names():
        pytest.skip("mohr_coulomb not registered in this tree")
    from spgfem.calibrate.study import load_study
    from spgfem.calibrate.workflow import run_study

    study = load_study(ROOT / "examples" / "calibration_mohr_coulomb_point.toml")
    out = run_study(study, client=client, out=tmp_path / "mc", progress=False)
    res = out["result"]
    assert res["verified"] is True, out["rounds"][-1].get("verification")
    # the known card: c = 10 kPa, φ = 30°
    assert res["values"]["card.CVAL"] == pytest.approx(1.0e4, rel=0.02)
    assert res["values"]["card.PHI"] == pytest.approx(math.radians(30.0), rel=0.02)
    for r in study.responses:
        assert abs(res["simulated"][r.name] - r.target) <= r.tolerance * abs(r.target)
    recs = ResultsTable(tmp_path / "mc" / "points.jsonl").load().values()
    assert len({r["worker"] for r in recs if r["status"] == "ok"}) == 2  # both workers did work


def test_worker_death_recorded_as_failure(client, tmp_path):
    pts = [{"card.CVAL": 1e4, "card.PHI": p} for p in (0.4, 0.65, 0.5)]
    r = PythonRunner("python:test_calibrate_dask:dying_model", {"ucs": {}})
    recs = run_points(pts, r, ["ucs"], tmp_path / "t.jsonl", client=client, progress=False)
    assert [x["status"] for x in recs] == ["ok", "failed", "ok"]
    assert recs[1]["error"]  # the message (KilledWorker ...) is kept
    assert recs[0]["responses"]["ucs"] == pytest.approx(2e4 * math.cos(0.4) / (1 - math.sin(0.4)), rel=1e-14)


SCRIPT = """
import json, os, sys
from spgfem.calibrate.run import run_points
from spgfem.calibrate.runners import PythonRunner
pts = json.load(open(sys.argv[1]))
k = int(sys.argv[3])
n = [0]
def stop(rec):
    n[0] += 1
    if n[0] >= k:
        os._exit(3)   # killed midway: no clean-up, futures in flight are lost
run_points(pts, PythonRunner("python:test_calibrate_dask:counting_model", {"ucs": {}}), ["ucs"], sys.argv[2],
           n_workers=2, progress=False, on_result=stop)
"""


def test_killed_study_resumes_without_rerunning_finished_points(client, tmp_path, monkeypatch):
    pts = [{"card.CVAL": 5e3 + 1e3 * i, "card.PHI": 0.4 + 0.01 * i} for i in range(12)]
    (tmp_path / "pts.json").write_text(json.dumps(pts))
    table = tmp_path / "points.jsonl"
    log1 = tmp_path / "calls1.log"
    env = dict(os.environ, SPGFEM_CALIB_LOG=str(log1),
               PYTHONPATH=os.pathsep.join([str(HERE), str(ROOT), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.Popen([sys.executable, "-c", SCRIPT, str(tmp_path / "pts.json"), str(table), "4"],
                            env=env, cwd=ROOT, start_new_session=True)
    try:
        rc = proc.wait()
    finally:
        try:  # the orphaned worker processes of the killed study (same new session / process group)
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    assert rc == 3
    first = ResultsTable(table).load()
    assert len(first) == 4 and all(r["status"] == "ok" for r in first.values())
    key = PythonRunner("python:test_calibrate_dask:counting_model", {"ucs": {}}).key
    # restart on the cluster: only the unfinished points run
    log2 = tmp_path / "calls2.log"
    monkeypatch.setenv("SPGFEM_CALIB_LOG", str(log2))
    # the worker-death test before kills workers and their nannies restart them: wait until both
    # are back, or the log variable reaches only the one that is up and the rerun may go to the
    # other (then nothing is logged; failed 2 of 3 times on a loaded machine)
    client.wait_for_workers(2, timeout=300)
    client.run(lambda p: os.environ.__setitem__("SPGFEM_CALIB_LOG", p), str(log2))
    recs = run_points(pts, PythonRunner("python:test_calibrate_dask:counting_model", {"ucs": {}}), ["ucs"], table,
                      client=client, progress=False)
    rerun = [json.loads(ln) for ln in log2.read_text().splitlines()]
    rerun_ids = {point_id(key, v) for v in rerun}
    assert len(rerun) == 8 and not rerun_ids & set(first)
    assert rerun_ids | set(first) == {point_id(key, p) for p in pts}
    assert [r["status"] for r in recs] == ["ok"] * 12
    for p, r in zip(pts, recs):
        c, phi = p["card.CVAL"], p["card.PHI"]
        assert r["responses"]["ucs"] == pytest.approx(2 * c * math.cos(phi) / (1 - math.sin(phi)), rel=1e-14)
    assert len(ResultsTable(table).load()) == 12


def test_existing_scheduler_by_address(client, tmp_path):
    """``--scheduler ADDRESS``: connect to a running scheduler instead of starting a cluster."""
    pts = [{"card.CVAL": 1e4, "card.PHI": p} for p in (0.4, 0.5)]
    r = PythonRunner("python:spgfem.calibrate.analytic:mohr_coulomb_strength", {"ucs": {}})
    recs = run_points(pts, r, ["ucs"], tmp_path / "t.jsonl", scheduler=client.scheduler.address, progress=False)
    assert [x["status"] for x in recs] == ["ok", "ok"]
    assert recs[1]["responses"]["ucs"] == pytest.approx(2e4 * math.cos(0.5) / (1 - math.sin(0.5)), rel=1e-14)
