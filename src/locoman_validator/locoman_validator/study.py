"""Dispersion studies: one plan validated on many dispersed plants (``dispersion.py``), how
often it succeeds and its worst case, in this process or on a Dask cluster.

The work of a study is its samples. Each runs on a worker as ``run_sample``: the worker
builds the validator once per scene from the files sent with the work (``SceneFiles``: the
scene, its robot file and its URDF, so that a worker needs no checkout of them) and keeps it
for the next samples. The scene files and the plan go to the cluster once, as the result of
a task of their own (so that the scheduler can make them again if the worker that holds
them dies); a sample's task carries only its index. Verdicts are small and are reduced as they arrive
(``StudyResult.add``): no profile of any sample is kept. A worker that dies mid-study has its
samples run again elsewhere by the scheduler, and the result counts them (``retried``: the
samples whose task was on a worker when it died).
"""

from __future__ import annotations

import copy
import hashlib
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from distributed import as_completed

from locoman_common.errors import ErrorCode, Outcome
from locoman_common.scene import Scene, read_scene
from locoman_validator.checks import Violation
from locoman_validator.dispersion import (
    DispersionOptions,
    PlantSample,
    inertial_links,
    sample_plant,
)
from locoman_validator.inputs import PlanInput, ValidationOptions
from locoman_validator.plant import RobotPlant
from locoman_validator.simulate import Validator

RATIOS = ("torque", "wrench", "velocity", "acceleration", "tracking")
RELEASE_EVERY = 64  # finished samples whose retry counts are read, and futures let go, at once


@dataclass(frozen=True)
class SceneFiles:
    """A scene file, its robot file and its URDF, as bytes by their paths relative to the
    folder that holds all three: what a worker needs to build the validator."""
    files: tuple[tuple[str, bytes], ...]
    scene: str  # the scene file's relative path

    @classmethod
    def of(cls, scene: Scene) -> SceneFiles:
        paths = [Path(scene.file).resolve(), Path(scene.robot.config.file).resolve(),
                 Path(scene.robot.config.urdf).resolve()]
        root = Path(*_common_parts(paths))
        return cls(tuple((str(p.relative_to(root)), p.read_bytes()) for p in paths),
                   str(paths[0].relative_to(root)))

    @property
    def key(self) -> str:
        digest = hashlib.sha256()
        for name, data in self.files:
            digest.update(name.encode() + b"\0" + data + b"\0")
        return digest.hexdigest()

    def materialize(self) -> Path:
        """A copy of the files in a new folder of this process's own: the scene file's path."""
        folder = Path(tempfile.mkdtemp(prefix=f"locoman_scene_{self.key[:12]}_"))
        for name, data in self.files:
            path = folder / name
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(data)
        return folder / self.scene

    def read(self) -> Scene:
        """The scene, read from a copy of the files (the validator's reading)."""
        return read_scene(self.materialize())


def _common_parts(paths: list[Path]) -> list[str]:
    parts = list(paths[0].parent.parts)
    for path in paths[1:]:
        other = path.parent.parts
        n = 0
        while n < min(len(parts), len(other)) and parts[n] == other[n]:
            n += 1
        parts = parts[:n]
    return parts


@dataclass(frozen=True)
class SampleVerdict:
    """What one sample's validation says: valid or not, the kinds (codes) of its
    violations, its worst ratios (``RATIOS``' order) and its violations if any."""
    index: int
    valid: bool
    codes: tuple[int, ...]
    ratios: tuple[float, ...]
    violations: tuple[Violation, ...]


@dataclass
class StudyResult:
    """A study's reduction: samples answered and valid, samples per violation code, the
    worst ratio of each quantity with the sample that had it, the first failing sample
    (lowest index; -1: none) and its violations, and the samples run again."""
    samples: int = 0
    valid: int = 0
    by_code: dict[int, int] = field(default_factory=dict)
    worst: dict[str, tuple[float, int]] = field(
        default_factory=lambda: {name: (0.0, -1) for name in RATIOS})
    first_failing: int = -1
    first_violations: tuple[Violation, ...] = ()
    retried: int = 0

    def add(self, verdict: SampleVerdict) -> None:
        self.samples += 1
        self.valid += verdict.valid
        for code in verdict.codes:
            self.by_code[code] = self.by_code.get(code, 0) + 1
        for name, ratio in zip(RATIOS, verdict.ratios):
            worst, index = self.worst[name]
            if ratio > worst or (ratio == worst and 0 <= verdict.index < index):
                self.worst[name] = (ratio, verdict.index)
        if not verdict.valid and (self.first_failing < 0 or verdict.index < self.first_failing):
            self.first_failing, self.first_violations = verdict.index, verdict.violations

    @property
    def pass_rate(self) -> float:
        return self.valid / self.samples if self.samples else 0.0


def with_sample(validator: Validator, options: DispersionOptions, seed: int, k: int
                ) -> Validator:
    """``validator`` on sample ``k`` of the study seeded ``seed``; the validator itself when
    every magnitude is 0."""
    if options.nominal:
        return validator
    nominal = validator.nominal
    return on_plant(validator, sample_plant(options, seed, k, inertial_links(nominal.text),
                                            len(nominal.joint_names)))


def on_plant(validator: Validator, sample: PlantSample) -> Validator:
    """A copy of ``validator`` whose plant is dispersed as ``sample`` says (the
    controller's model, collision model and limits are shared)."""
    nominal = validator.nominal
    other = copy.copy(validator)
    other.actual = RobotPlant(nominal.urdf, nominal.joint_names, nominal.interface_links,
                              nominal.gravity, 1.0 + validator.options.model_uncertainty,
                              sample, nominal.source_text)
    return other


def verdict_of(validator: Validator, plan: PlanInput, options: DispersionOptions, seed: int,
               k: int) -> Outcome[SampleVerdict]:
    """Sample ``k``'s verdict on ``plan``; INVALID_GOAL when the plan cannot be simulated."""
    outcome = with_sample(validator, options, seed, k).validate(plan)
    if not outcome.ok:
        return outcome
    report = outcome.value
    ratios = (report.max_torque_ratio, report.max_wrench_ratio, report.max_velocity_ratio,
              report.max_acceleration_ratio, report.max_tracking_ratio)
    return Outcome.success(SampleVerdict(k, report.valid,
                                         tuple(sorted({v.code for v in report.violations})),
                                         tuple(float(r) for r in ratios),
                                         tuple(report.violations)))


_VALIDATORS: dict[tuple[str, str], Validator] = {}  # a worker's, per scene


def run_sample(files: SceneFiles, validation: ValidationOptions, plan: PlanInput,
               options: DispersionOptions, seed: int, k: int) -> Outcome[SampleVerdict]:
    """A worker's task: sample ``k``, with the validator of ``files`` built once per worker."""
    key = (files.key, repr(validation))
    if key not in _VALIDATORS:
        _VALIDATORS[key] = Validator(files.read(), validation)
    return verdict_of(_VALIDATORS[key], plan, options, seed, k)


def run_study(validator: Validator, plan: PlanInput, options: DispersionOptions, count: int,
              seed: int, client=None,
              on_progress: Callable[[SampleVerdict, int, int], None] | None = None,
              should_stop: Callable[[], bool] | None = None) -> Outcome[StudyResult]:
    """Validate ``plan`` on ``count`` dispersed plants (samples 0..count-1 of ``seed``): on
    the Dask ``client``'s cluster, or in this process when it is None. ``on_progress(verdict,
    done, count)`` after each sample; CANCELED within a second once ``should_stop()`` is true."""
    result = StudyResult()
    if client is None:
        for k in range(count):
            if should_stop is not None and should_stop():
                return Outcome.failure(ErrorCode.CANCELED, "The dispersion study was canceled.")
            verdict = verdict_of(validator, plan, options, seed, k)
            if not verdict.ok:
                return verdict
            result.add(verdict.value)
            if on_progress is not None:
                on_progress(verdict.value, result.samples, count)
        return Outcome.success(result)
    return _on_cluster(client, validator, plan, options, count, seed, result, on_progress,
                       should_stop)


def _on_cluster(client, validator: Validator, plan: PlanInput, options: DispersionOptions,
                count: int, seed: int, result: StudyResult, on_progress, should_stop
                ) -> Outcome[StudyResult]:
    files, shared_plan = (client.submit(_kept, value, pure=False)
                          for value in (SceneFiles.of(validator.scene), plan))
    study = hashlib.sha256(f"{time.time_ns()}:{seed}:{count}".encode()).hexdigest()[:12]
    futures = {k: client.submit(run_sample, files, validator.options, shared_plan, options,
                                seed, k, key=f"locoman-sample-{study}-{k}", pure=False)
               for k in range(count)}
    pending = as_completed(list(futures.values()), loop=client.loop)
    finished: list[int] = []  # samples answered whose retry counts are not read yet
    try:
        while not pending.is_empty():
            if should_stop is not None and should_stop():
                return Outcome.failure(ErrorCode.CANCELED, "The dispersion study was canceled.")
            for future in pending.next_batch(block=False) or []:
                try:
                    verdict = future.result()
                except Exception as error:  # a worker's exception, raised here by Dask
                    return Outcome.failure(ErrorCode.INTERNAL_ERROR,
                                           f"A dispersion sample failed on a worker: {error!r}")
                if not verdict.ok:
                    return verdict
                result.add(verdict.value)
                finished.append(verdict.value.index)
                if on_progress is not None:
                    on_progress(verdict.value, result.samples, count)
            if len(finished) >= RELEASE_EVERY or (pending.is_empty() and finished):
                result.retried += _retried(client, [futures[k].key for k in finished])
                for k in finished:
                    del futures[k]  # its result is reduced: let Dask forget it
                finished.clear()
            if not pending.is_empty():
                time.sleep(0.05)
    finally:
        client.cancel([*futures.values(), files, shared_plan])
    return Outcome.success(result)


def _kept(value):
    """A task whose result is its argument: data the scheduler can make again."""
    return value


def _retried(client, keys: list[str]) -> int:
    """How many of the finished tasks ``keys`` were on a worker when it died."""
    def count(dask_scheduler, keys=keys):
        return sum(1 for k in keys if k in dask_scheduler.tasks
                   and dask_scheduler.tasks[k].suspicious > 0)
    return client.run_on_scheduler(count)
