"""Robustness campaigns (`vsa2gen campaign`): seeding, criteria, a 20-draw campaign on a LocalCluster,
the same campaign on an external scheduler with two workers (one killed mid-run), `--index`, Ctrl-C,
bad input, and the build cache under concurrent processes."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import psutil
import pytest

from vsa2gen import cli, params
from vsa2gen.campaign import draws, evaluate, execute, report, summary
from vsa2gen.campaign.draws import FACTORS, FACTOR_NAMES
from vsa2gen.sim.scenarios.perturbed import PERTURB_REST_TOL

BIN = Path(sys.executable).parent
N = 20
SEED = 7
LAW = "paper"
MACHINE_KEYS = ("wall_s", "workers")  # the only keys that may differ between runs of the same campaign


def _same(a: dict, b: dict) -> dict:
    return {k: v for k, v in a.items() if k not in MACHINE_KEYS}


@pytest.fixture(scope="module")
def local(tmp_path_factory) -> tuple[dict, Path]:
    """A 20-draw campaign on the default LocalCluster, through the command line."""
    out = tmp_path_factory.mktemp("campaign")
    assert cli.main(["campaign", "--law", LAW, "--draws", str(N), "--seed", str(SEED), "--out", str(out)]) == 0
    return json.loads((out / f"campaign-{LAW}.json").read_text()), out


# -- seeding


def test_draw_is_the_index_th_child_of_the_seed_sequence() -> None:
    """Draw I of seed S is numpy's SeedSequence(S).spawn(...)[I], one uniform per factor in order."""
    children = np.random.SeedSequence(SEED).spawn(5)
    for i in (0, 3, 4):
        g = np.random.default_rng(children[i])
        want = [g.uniform(f.low, f.high) for f in FACTORS]
        assert draws.draw(SEED, i).factors == tuple(want)
    assert draws.draw(SEED, 3) == draws.draw(SEED, 3)  # pure
    assert draws.draw(SEED, 3) != draws.draw(SEED, 2) != draws.draw(SEED + 1, 2)
    many = np.array([draws.draw(1, i).factors for i in range(300)])
    for j, f in enumerate(FACTORS):
        assert f.low <= many[:, j].min() and many[:, j].max() <= f.high
        assert many[:, j].min() < f.low + 0.05 * (f.high - f.low) and many[:, j].max() > f.high - 0.05 * (f.high - f.low)


@pytest.mark.parametrize("seed, index, word", [(-1, 0, "seed"), (0, -2, "index"), (1.5, 0, "seed"), (0, True, "index")])
def test_bad_seed_or_index(seed, index, word) -> None:
    with pytest.raises(ValueError, match=rf"^{word} .* must be an integer >= 0"):
        draws.draw(seed, index)


def test_draw_plant_scales_the_paper_preset() -> None:
    d = draws.draw(SEED, 11)
    f = d.as_dict()
    p0 = params.PAPER
    plant = d.plant(evaluate.DESIGN.obstacle)
    p = plant.params
    assert (p.B, p.M, p.Dq, p.mgd) == (p0.B * f["B"], p0.M * f["M"], p0.Dq * f["Dq"], p0.mgd * f["mgd"])
    assert p.D == 0.0 and f["D"] != 1.0  # D = 0 in the paper preset: its factor changes nothing
    assert p.r_over_l == p0.r_over_l and plant.k_scale == (1.0, 1.0)
    assert (p.k1, p.k2) == plant.k == (p0.k1 * f["k1"], p0.k2 * f["k2"])  # the factors are the plant's springs


# -- criteria


def _metrics(**changes) -> dict:
    m = {"fault_rc": 0, "faults": [], "t_fault_s": None, "stopped": None, "in_contact_at_end": True,
         "q_final_rad": 1.1, "max_abs_dq_last_0.5s_rad_s": 1e-3, "r_final": -10.5, "tau_K_final": -10.0,
         "r_final_rel_error": 0.05}
    return {**m, **changes}


def test_criteria_at_their_limits() -> None:
    ok = evaluate.criteria(_metrics())
    assert all(ok.values()) and evaluate.reason(_metrics(), ok) == ""  # |r - tau_K| = 5 % exactly passes
    bad = evaluate.criteria(_metrics(r_final_rel_error=0.0501, **{"max_abs_dq_last_0.5s_rad_s": PERTURB_REST_TOL}))
    assert bad == {"no_fault": True, "in_contact_at_5s": True, "at_rest_at_5s": False, "r_within_5pct_of_tau_K": False}
    assert "5.01 % of |tau_K|" in evaluate.reason(_metrics(r_final_rel_error=0.0501), evaluate.criteria(
        _metrics(r_final_rel_error=0.0501)))
    faulted = _metrics(fault_rc=-3, faults=["singular"], t_fault_s=0.129)
    assert evaluate.criteria(faulted)["no_fault"] is False
    assert "fault singular at t = 0.129 s" in evaluate.reason(faulted, evaluate.criteria(faulted))
    stopped = evaluate.criteria(_metrics(stopped="plant left its domain"))
    assert not any(stopped.values())  # a run that stopped early meets nothing at 5 s
    free = evaluate.criteria(_metrics(in_contact_at_end=False, tau_K_final=0.0, r_final_rel_error=None))
    assert not free["in_contact_at_5s"] and not free["r_within_5pct_of_tau_K"]


def test_spec_rejects_bad_settings() -> None:
    with pytest.raises(ValueError, match="law 'fast' is invalid"):
        evaluate.Spec(law="fast")
    with pytest.raises(ValueError, match="rate 10.0 Hz is invalid"):
        evaluate.Spec(rate_hz=10.0)
    with pytest.raises(ValueError, match="precision 'f16' is invalid"):
        evaluate.Spec(precision="f16")
    with pytest.raises(ValueError, match="draws 0 is invalid"):
        execute.run(evaluate.Spec(law=LAW), 0)
    with pytest.raises(ValueError, match="scheduler address 'localhost:8786' is invalid"):
        execute.run(evaluate.Spec(law=LAW), 1, scheduler="localhost:8786")


def test_batches_cover_every_draw_once() -> None:
    for n in (1, 7, 20, 39, 40, 1000, 1234):
        b = list(execute.batches(n, execute.batch_size(n)))
        assert [i for t in b for i in t] == list(range(n))
        assert max(map(len, b)) <= execute.MAX_BATCH
    assert execute.batch_size(20) == 1 and execute.batch_size(1000) == 25


# -- the campaign on a LocalCluster


def test_local_campaign(local) -> None:
    res, out = local
    for key in ("law", "draws", "seed", "rate_hz", "precision", "pass_fraction", "failures", "criterion_fractions",
                "wall_s", "workers"):
        assert key in res, key
    assert (res["law"], res["draws"], res["seed"], res["rate_hz"], res["precision"]) == (LAW, N, SEED, 1000.0, "f64")
    assert res["workers"] == execute.local_workers()
    assert res["samples"]["index"] == list(range(N))
    fails = res["failures"]
    assert [f["index"] for f in fails] == [i for i, ok in zip(range(N), res["samples"]["passed"]) if not ok]
    assert res["pass_fraction"] == (N - len(fails)) / N
    for c, frac in res["criterion_fractions"].items():
        assert frac == (N - sum(not f["criteria"][c] for f in fails)) / N  # a passing draw meets every one
    for f in fails:
        assert f["reason"] and set(f["parameters"]) >= {"k1", "k2", "B", "M", "Dq", "D", "mgd", "factors"}
        assert f["parameters"]["factors"] == dict(zip(FACTOR_NAMES, draws.draw(SEED, f["index"]).factors))
    # The printed data (M = 0.1, Dq = 100) under the paper's law: the perturbed scenario already shows
    # that 10 % in M or B makes the decoupling singular, so most draws fault.
    assert res["criterion_fractions"]["no_fault"] < 0.8
    assert {d["factor"] for d in res["influence"]} == set(FACTOR_NAMES)
    assert (out / f"campaign-{LAW}.png").stat().st_size > 20_000


def test_local_campaign_matches_serial_evaluation(local) -> None:
    """The records gathered from the workers are the ones this process computes for the same draws."""
    res, _ = local
    spec = evaluate.Spec(law=LAW, seed=SEED)
    for i in (0, N - 1):
        rec = json.loads(json.dumps(evaluate.evaluate(spec, i)))
        assert rec["passed"] == res["samples"]["passed"][i]
        assert rec["severity"] == res["samples"]["severity"][i]
        if not rec["passed"]:
            f = next(f for f in res["failures"] if f["index"] == i)
            assert (f["reason"], f["metrics"], f["parameters"]) == (rec["reason"], rec["metrics"], rec["parameters"])


def test_robust_law_passes_draws_the_paper_law_fails(local) -> None:
    """The same plants under the robust law (serially, in this process): in contact, at rest,
    r = tau_K, where the paper's law faults or diverges."""
    res, _ = local
    spec = evaluate.Spec(law="robust", seed=SEED)
    for f in res["failures"][:3]:
        rec = evaluate.evaluate(spec, f["index"])
        assert rec["passed"], rec["reason"]
        assert rec["parameters"] == f["parameters"]
        assert rec["metrics"]["r_final_rel_error"] < 0.05 and rec["metrics"]["tau_K_final"] < 0


def test_index_reproduces_a_failed_draw(local, tmp_path) -> None:
    res, _ = local
    fail = res["failures"][-1]
    i = fail["index"]
    assert cli.main(["campaign", "--law", LAW, "--seed", str(SEED), "--index", str(i), "--out", str(tmp_path)]) == 0
    one = json.loads((tmp_path / f"campaign-{LAW}-draw-{i}.json").read_text())
    assert (tmp_path / f"campaign-{LAW}-draw-{i}.png").stat().st_size > 20_000
    m = one["metrics"]
    assert m["passed"] is False and m["reason"] == fail["reason"] and m["criteria"] == fail["criteria"]
    assert {k: m[k] for k in fail["metrics"]} == fail["metrics"]  # exactly, float for float
    assert one["draw"] == {"seed": SEED, "index": i, "parameters": fail["parameters"]}
    assert one["run"]["plant"]["params"]["k1"] == fail["parameters"]["k1"]
    assert one["run"]["plant"]["params"]["k2"] == fail["parameters"]["k2"]
    assert one["run"]["runtime_config"]["params"]["M"] == params.PAPER.M  # the controller keeps the nominal model
    assert one["run"]["plant"]["params"]["M"] == fail["parameters"]["M"]


def test_report_section(local, tmp_path) -> None:
    res, out = local
    (tmp_path / "report.md").write_text("# report\n\nbefore\n")
    (tmp_path / f"campaign-{LAW}.json").write_text(json.dumps(res))
    assert report.update(tmp_path) == tmp_path / "report.md"
    first = (tmp_path / "report.md").read_text()
    assert first.startswith("# report\n\nbefore\n") and first.count(report.BEGIN) == 1
    row = next(line for line in first.splitlines() if line.startswith(f"| {LAW} |"))
    assert f"| {res['pass_fraction']:.4g} |" in row and f"| {len(res['failures'])} |" in row
    report.update(tmp_path)  # refreshed in place, not appended twice
    assert (tmp_path / "report.md").read_text() == first
    assert report.update(tmp_path / "nothing") is None


# -- the same campaign on an external scheduler


def _start(args: list[str], log: Path) -> subprocess.Popen:
    return subprocess.Popen([str(BIN / "dask"), *args], stdout=subprocess.DEVNULL, stderr=log.open("w"),
                            start_new_session=True)


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        os.kill(proc.pid, signal.SIGTERM)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait(10)


@pytest.fixture
def cluster(tmp_path):
    """`dask scheduler` and two `dask worker`s (no nanny: the pid is the worker), stopped by their pids."""
    sched_file = tmp_path / "scheduler.json"
    procs = [_start(["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file",
                     str(sched_file), "--idle-timeout", "300s"], tmp_path / "scheduler.log")]
    try:
        t0 = time.monotonic()
        while not sched_file.is_file() or not sched_file.read_text().strip():
            assert procs[0].poll() is None and time.monotonic() - t0 < 60, (tmp_path / "scheduler.log").read_text()
            time.sleep(0.2)
        address = json.loads(sched_file.read_text())["address"]
        for k in range(2):
            procs.append(_start(["worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard", "--host",
                                 "127.0.0.1", "--death-timeout", "60s", "--name", f"w{k}"], tmp_path / f"w{k}.log"))
        from distributed import Client

        with Client(address, timeout="30s") as c:
            c.wait_for_workers(2, timeout=60)
        yield address, procs
    finally:
        for p in reversed(procs):
            _stop(p)


def test_external_scheduler_gives_the_same_json(local, cluster) -> None:
    """Same seed, same JSON (apart from wall time and workers) on a LocalCluster and on an external
    scheduler with two workers, even when one of them is killed after the first batch (its tasks are
    rerun on the other)."""
    res_local, _ = local
    address, procs = cluster
    killed = []

    def kill_one(done: int, total: int, passed: int) -> None:
        if done and not killed:
            os.kill(procs[2].pid, signal.SIGKILL)
            killed.append(done)

    outcome = execute.run(evaluate.Spec(law=LAW, seed=SEED), N, scheduler=address, progress=kill_one)
    res = json.loads(json.dumps(summary.summarise(evaluate.Spec(law=LAW, seed=SEED), outcome)))
    assert killed and killed[0] < N and procs[2].wait(10) == -signal.SIGKILL
    assert res["workers"] == 2
    assert _same(res, res_local) == _same(res_local, res_local)


def test_unreachable_scheduler() -> None:
    with pytest.raises(ValueError, match="scheduler tcp://127.0.0.1:9 is not reachable"):
        execute.run(evaluate.Spec(law=LAW), 1, scheduler="tcp://127.0.0.1:9", timeout_s=2)


# -- command line


@pytest.mark.parametrize("argv, message", [
    (["--draws", "0"], "draws 0 is invalid"),
    (["--seed", "-3", "--draws", "2"], "seed -3 is invalid"),
    ([], "--draws N is required"),
    (["--draws", "5", "--index", "5"], "index 5 is invalid: must be in [0, 4]"),
    (["--index", "-1"], "index -1 is invalid"),
    (["--draws", "2", "--scheduler", "8786"], "scheduler address '8786' is invalid"),
])
def test_cli_errors(argv, message, capsys, tmp_path) -> None:
    assert cli.main(["campaign", "--law", LAW, "--out", str(tmp_path), *argv]) == 2
    assert message in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def _ignores_sigint(pid: int) -> bool:
    line = next(ln for ln in Path(f"/proc/{pid}/status").read_text().splitlines() if ln.startswith("SigIgn:"))
    return bool(int(line.split()[1], 16) & (1 << (signal.SIGINT - 1)))


@pytest.mark.skipif(not Path("/proc/self/status").is_file(), reason="needs /proc (Linux)")
def test_ctrl_c_cancels_cleanly(tmp_path) -> None:
    """Ctrl-C on a terminal (SIGINT to the whole process group) during a campaign: exit code 130,
    nothing written, no traceback, no worker process left behind."""
    proc = subprocess.Popen([str(BIN / "vsa2gen"), "campaign", "--law", LAW, "--draws", "2000", "--out",
                             str(tmp_path)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    me = psutil.Process(proc.pid)
    t0 = time.monotonic()
    workers: list[psutil.Process] = []
    # Until the cluster is up the campaign ignores SIGINT (its workers inherit that); wait for the
    # worker processes and for the campaign to take SIGINT again.
    while len(workers) < execute.local_workers() or _ignores_sigint(proc.pid):
        if proc.poll() is not None or time.monotonic() - t0 > 300:
            # Stopped here, not left to run its 2000 draws (ten minutes) under the failure message.
            os.killpg(proc.pid, signal.SIGKILL)
            out, err = proc.communicate()
            pytest.fail(f"the campaign exited or its {execute.local_workers()} workers did not come up within "
                        f"300 s ({len(workers)} seen): {err[-2000:]}")
        time.sleep(0.2)
        workers = [c for c in me.children(recursive=True) if "python" in c.name().lower()]
    assert all(_ignores_sigint(w.pid) for w in workers)
    time.sleep(1)  # the first tasks are running
    os.killpg(proc.pid, signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "cancelled after" in err and "nothing written" in err and "Traceback" not in err, err
    assert not list(tmp_path.glob("campaign-*"))
    gone, alive = psutil.wait_procs(workers, timeout=20)
    assert not alive, [p.pid for p in alive]


# -- the build cache under concurrent workers


_BUILD = """
import sys
from pathlib import Path
from vsa2gen import compiled
from vsa2gen.sim import plant

real = compiled._compile_module
def counted(*args, **kw):
    with open(sys.argv[1], "a") as fh:
        fh.write("compiled\\n")
    return real(*args, **kw)
compiled._compile_module = counted
ffi, lib = plant._c_lib()
print(ffi.sizeof("vsa2_plant"))
"""


def test_concurrent_processes_compile_a_build_once(tmp_path) -> None:
    """Three processes that need the same (uncached) build at once: one compiles, all load it, and the
    cache holds one module and no temporary folder."""
    env = {**os.environ, "VSA2GEN_BUILD_DIR": str(tmp_path / "build")}
    count = tmp_path / "count"
    procs = [subprocess.Popen([sys.executable, "-c", _BUILD, str(count)], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(3)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), [e for _, e in outs]
    assert len({o for o, _ in outs}) == 1
    assert count.read_text().splitlines() == ["compiled"]
    cached = sorted(p.name for p in (tmp_path / "build" / "cffi").iterdir())
    assert len([n for n in cached if n.endswith(".so")]) == 1
    assert all(n.endswith((".so", ".lock")) for n in cached), cached


def test_commanded_campaign_counts_false_alarms_and_faults_apart(tmp_path) -> None:
    """`--scenario commanded`: random plants, limits inside the detection rule, a 100 Hz host; each draw
    passes (no fault, no detection without contact, the reference within its limits), the residual
    stays within the rule's bound, and the JSON counts false alarms and faults separately; --index
    reruns one draw to the same record."""
    from vsa2gen.campaign import commanded
    assert cli.main(["campaign", "--scenario", "commanded", "--law", "robust", "--draws", "6", "--seed", "0",
                     "--out", str(tmp_path)]) == 0
    res = json.loads((tmp_path / "campaign-commanded-robust.json").read_text())
    assert res["scenario"] == "commanded" and res["draws"] == 6
    assert res["false_alarms"] == 0 and res["faults"] == 0 and res["pass_fraction"] == 1.0
    assert set(res["criterion_fractions"]) == set(commanded.CRITERIA)
    assert (tmp_path / "campaign-commanded-robust.png").stat().st_size > 10_000
    assert res["max_abs_r_filtered"] < 0.6 * res["setup"]["r_coll"]
    assert cli.main(["campaign", "--scenario", "commanded", "--law", "robust", "--seed", "0", "--index", "2",
                     "--out", str(tmp_path)]) == 0
    one = json.loads((tmp_path / "campaign-commanded-robust-draw-2.json").read_text())
    assert one["passed"] and one["metrics"]["max_abs_r_filtered"] <= one["metrics"]["rule_bound"]
    assert one["metrics"]["max_abs_r_filtered"] == pytest.approx(
        res["samples"]["severity"][2] * res["setup"]["r_coll"], rel=1e-12)


def test_commanded_campaign_on_fixed_plants_and_in_pieces(tmp_path, capsys) -> None:
    """`--plant nominal` (the controller's model, the runtime's default detection: r_coll 5 N mm, no
    filter) and `--plant perturbed` (the Figs. 15-17 perturbation, 50 Hz / 50 N mm); `--start S` runs
    draws S .. N-1 only, each the same draw as in the whole campaign (it depends on (seed, index)):
    its record equals the `--index` rerun's, and the same index sees the same limits and commands
    on every plant."""
    from vsa2gen.campaign import commanded
    from vsa2gen.runtime import RuntimeConfig
    assert cli.main(["campaign", "--scenario", "commanded", "--plant", "perturbed", "--law", "robust", "--draws", "4",
                     "--start", "2", "--out", str(tmp_path)]) == 0
    res = json.loads((tmp_path / "campaign-commanded-perturbed-robust-2-3.json").read_text())
    assert res["plant"] == "perturbed" and res["draws"] == 2 and res["samples"]["index"] == [2, 3]
    assert (res["setup"]["r_coll"], res["setup"]["r_filter_hz"]) == (50.0, 50.0) and res["influence"] == []
    assert res["false_alarms"] == 0 and res["faults"] == 0
    assert "--plant perturbed" in res["rerun"]
    assert cli.main(["campaign", "--scenario", "commanded", "--plant", "perturbed", "--law", "robust", "--index", "3",
                     "--out", str(tmp_path)]) == 0
    one = json.loads((tmp_path / "campaign-commanded-perturbed-robust-draw-3.json").read_text())
    assert one["metrics"]["max_abs_r_filtered"] == res["samples"]["severity"][1] * 50.0
    assert one["parameters"]["factors"]["k1"] == 1.05 and one["parameters"]["model_inertia_factor"] == 1.3
    nom = commanded.evaluate(evaluate.Spec(scenario="commanded", plant="nominal"), 3)
    default = RuntimeConfig()
    assert nom["passed"] and nom["parameters"]["limits"] == one["parameters"]["limits"]
    # The exact model: the residual stays at rounding and model-free noise, far below r_coll = 5 N mm.
    assert nom["metrics"]["max_abs_r_filtered"] < 1e-2 * default.r_coll
    with pytest.raises(ValueError, match="plant 'nominal' is invalid"):
        evaluate.Spec(scenario="perturbed", plant="nominal")
    assert cli.main(["campaign", "--scenario", "commanded", "--law", "robust", "--draws", "4", "--start", "4"]) != 0
    assert "start 4 is invalid: must be in [0, 3] for --draws 4" in capsys.readouterr().err
