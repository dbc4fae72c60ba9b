"""Dispersion studies and batches on a real Dask cluster: a `dask scheduler` and two
`dask worker`s started here as subprocesses on 127.0.0.1 (no mocks), and stopped after."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import yaml
from ros_harness import ROOT
from validator_plans import as_input

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src" / "locoman_validator" / "test"))
from validator_hand_plans import standing  # noqa: E402

from locoman_common.cluster import close_client, open_client
from locoman_common.errors import ErrorCode
from locoman_planner.ros.batch_command import plan_goal
from locoman_validator.dispersion import DispersionOptions
from locoman_validator.simulate import ValidationOptions, Validator
from locoman_validator.study import SceneFiles, StudyResult, run_study, verdict_of

DASK = str(Path(sys.executable).parent / "dask")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Cluster:
    """A scheduler and ``workers`` workers (one thread each, no nanny: a killed worker
    stays dead), on 127.0.0.1."""

    def __init__(self, workers: int = 2) -> None:
        port = _free_port()
        self.address = f"tcp://127.0.0.1:{port}"
        quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
        self.scheduler = subprocess.Popen([DASK, "scheduler", "--host", "127.0.0.1", "--port",
                                           str(port), "--no-dashboard"], **quiet)
        self.workers = [subprocess.Popen([DASK, "worker", self.address, "--nthreads", "1",
                                          "--no-nanny", "--no-dashboard", "--host",
                                          "127.0.0.1"], **quiet) for _ in range(workers)]
        client = open_client(self.address, 30.0)
        assert client.ok, client.message
        self.client = client.value
        self.client.wait_for_workers(workers, timeout=60)

    def stop(self) -> None:
        close_client(self.client)
        for process in [*self.workers, self.scheduler]:
            if process.poll() is None:
                process.terminate()
        for process in [*self.workers, self.scheduler]:
            try:
                process.wait(10)
            except subprocess.TimeoutExpired:
                process.kill()


@pytest.fixture(scope="module")
def cluster():
    started = Cluster()
    yield started
    started.stop()


@pytest.fixture(scope="module")
def validator(scene):
    return Validator(scene, ValidationOptions())


# Mass, centres of mass, payload and friction: no sensor noise or delay, so that the stretches
# where the robot stands still are simulated once (4 samples of D1 take about 10 s here).
QUIET = DispersionOptions(sensor_sigma=0.0, delay_max=0)


@pytest.mark.slow
def test_4_dispersions_of_d1_on_the_cluster_are_those_of_this_process(cluster, validator,
                                                                      scene, d1):
    """The cluster's verdict of every sample, reduced as this process would; the first and
    the last checked here, sample by sample (each costs seconds to simulate)."""
    plan = as_input(scene, d1)
    verdicts = {}
    there = run_study(validator, plan, QUIET, 4, 7, cluster.client,
                      on_progress=lambda v, done, n: verdicts.__setitem__(v.index, v))
    assert there.ok, there.message
    assert sorted(verdicts) == list(range(4)) and there.value.retried == 0
    reduced = StudyResult()
    for k in range(4):
        reduced.add(verdicts[k])
    assert there.value == reduced
    for k in (0, 3):
        here = verdict_of(validator, plan, QUIET, 7, k)
        assert here.ok and here.value == verdicts[k], k


def test_noise_and_delay_on_the_cluster_match_this_process(cluster, validator, scene):
    """The default magnitudes (sensor noise and a delay too) on a plan standing still."""
    plan = standing(scene, seconds=0.3)
    there = run_study(validator, plan, DispersionOptions(), 4, 3, cluster.client)
    here = run_study(validator, plan, DispersionOptions(), 4, 3)
    assert there.ok and here.ok
    assert there.value == here.value


def test_a_worker_killed_mid_study_has_its_samples_run_again(validator, scene):
    own = Cluster()
    try:
        plan = standing(scene, seconds=0.3)
        done: list[int] = []
        killed = threading.Event()

        def progress(verdict, count, total):
            done.append(count)
            if count == 2 and not killed.is_set():
                killed.set()
                os.kill(own.workers[0].pid, signal.SIGKILL)

        result = run_study(validator, plan, DispersionOptions(), 10, 5, own.client,
                           on_progress=progress)
        assert killed.is_set() and result.ok, result.message
        assert result.value.samples == 10 and done[-1] == 10
        assert result.value.retried >= 1
        alone = run_study(validator, plan, DispersionOptions(), 10, 5)
        assert result.value.valid == alone.value.valid
        assert result.value.worst == alone.value.worst
    finally:
        own.stop()


def test_a_batch_of_4_goals_on_the_cluster_plans_as_one_by_one(cluster, scene):
    files = SceneFiles.of(scene)
    goals = [yaml.safe_load((ROOT / "config" / "tasks" / f"{n}.yaml").read_text())
             for n in ("D1", "D2")]
    jobs = [(goal, seed) for goal in goals for seed in (1, 2)]
    futures = [cluster.client.submit(plan_goal, files, goal, seed, None, 0, pure=False)
               for goal, seed in jobs]
    there = [f.result() for f in futures]
    here = [plan_goal(files, goal, seed, None, 0) for goal, seed in jobs]
    assert all(row["outcome"] == "SUCCESS" for row in here)
    assert [row["plan"] for row in there] == [row["plan"] for row in here]


def test_a_scheduler_that_does_not_answer_is_not_available_and_named():
    address = f"tcp://127.0.0.1:{_free_port()}"
    began = time.monotonic()
    outcome = open_client(address, 2.0)
    assert outcome.code == ErrorCode.NOT_AVAILABLE and address in outcome.message
    assert time.monotonic() - began < 30  # an answer, not a hang
