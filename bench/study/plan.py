"""Resolve a study into tasks: one configuration per point, validated, keyed for resume.

Every point's overrides (``[study.base]``, its case, its axis values) are applied to the study's
config files as ``--set`` would and validated like any config; an error names the study file and
the key that gave the value. The keys ``road.*``, ``torque.*`` and ``window.*`` are the replay's
own (:class:`ReplayKeys`), not config keys.

A task's ``key`` hashes the resolved configuration, the replay keys, the seed, the run kind and
the package version: the results store is keyed by it. Vibration points whose configuration
differs only in ``[vehicle]`` or the replay keys share one motor run (``motor_key``).
"""

from __future__ import annotations

import copy
import hashlib
import json
from dataclasses import dataclass
from importlib.metadata import version
from typing import Any

import tomli_w
from pydantic import Field, ValidationError, field_validator

from bench.config import Config, Document, apply_overrides, load_document, validate
from bench.config.loading import describe
from bench.errors import ConfigError
from bench.study.design import Point, design_points
from bench.study.spec import CASE_AXIS, RunKind, Scalar, Study, _Strict, axis_key
from sim.road_classes import ROAD_CLASSES

REPLAY_TABLES = ("road", "torque", "window")
PACKAGE = "iwm-bench"


class ReplayKeys(_Strict):
    """The vibration point's own keys: the road, how the torque becomes Fe, the windows."""

    road_class: str = Field(default="B", alias="road.class")
    speed_m_s: float = Field(default=30.0, gt=0, le=100, alias="road.speed_m_s")
    ripple_only: bool = Field(default=False, alias="torque.ripple_only")
    early_s: float = Field(default=0.1, ge=0, alias="window.early_s")
    late_s: float = Field(default=1.7, ge=0, alias="window.late_s")
    half_width_s: float = Field(default=0.1, gt=0, alias="window.half_width_s")

    @field_validator("road_class")
    @classmethod
    def _known_class(cls, value: str) -> str:
        if value.upper() not in ROAD_CLASSES:
            raise ValueError(f"must be one of {', '.join(ROAD_CLASSES)}")
        return value.upper()


@dataclass(frozen=True)
class Task:
    """One point and seed: what a worker runs, and its key in the results store."""

    point: int
    seed: int
    key: str
    run: RunKind
    config: Config
    replay: ReplayKeys
    config_overrides: tuple[str, ...]  # the point's config keys as --set texts
    motor_key: str = ""  # vibration: the shared motor run


@dataclass(frozen=True)
class Plan:
    """Every task of a study, in point order then seed order, and the design's points."""

    study: Study
    points: list[Point]
    tasks: list[Task]
    version: str

    @property
    def axes(self) -> list[str]:
        return list(self.points[0]) if self.points else []


def package_version() -> str:
    return version(PACKAGE)


def toml_value(value: Scalar) -> str:
    """A value as TOML text (what follows ``=`` in ``--set key=value``)."""
    return tomli_w.dumps({"v": value}).removeprefix("v = ").strip()


def _digest(obj: Any) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True).encode()).hexdigest()[:20]


def _origins(study: Study, point: Point) -> list[tuple[str, str, Scalar]]:
    """``(study-file key, name, value)`` of every override of a point, base first."""
    s = study.section
    found = [(f'study.base."{k}"', k, v) for k, v in s.base.items()]
    case = point.get(CASE_AXIS)
    if isinstance(case, str) and case in s.cases:
        found += [(f'study.cases.{case}."{k}"', k, v) for k, v in s.cases[case].items()]
    found += [(axis_key(k), k, v) for k, v in point.items() if k != CASE_AXIS]
    return found


def _is_replay_key(name: str) -> bool:
    return name.split(".", 1)[0] in REPLAY_TABLES


class _Resolver:
    def __init__(self, study: Study) -> None:
        self.study = study
        self.base = Document()
        for path in study.config_files:
            load_document(path, self.base)
        self.cache: dict[tuple[str, ...], Config] = {}

    def config(self, overrides: list[tuple[str, str, Scalar]]) -> tuple[Config, tuple[str, ...]]:
        texts = tuple(f"{name}={toml_value(value)}" for _, name, value in overrides)
        if texts not in self.cache:
            doc = copy.deepcopy(self.base)
            try:
                apply_overrides(doc, texts)
                self.cache[texts] = validate(doc)
            except ConfigError as exc:
                raise self._named(exc, overrides) from None
        return self.cache[texts], texts

    def _named(self, exc: ConfigError, overrides: list[tuple[str, str, Scalar]]) -> ConfigError:
        for origin, name, value in reversed(overrides):
            if exc.source == f"--set {name}={toml_value(value)}":
                return self.study.error(origin, f"{exc.key}: {exc.message}" if exc.key
                                        else exc.message)
        return exc  # the config files themselves are wrong: the error names them

    def replay(self, overrides: list[tuple[str, str, Scalar]]) -> ReplayKeys:
        values = {name: value for _, name, value in overrides}
        try:
            return ReplayKeys.model_validate(values)
        except ValidationError as exc:
            first = exc.errors()[0]
            name = str(first["loc"][0]) if first["loc"] else ""
            origin = next((o for o, n, _ in reversed(overrides) if n == name), "study")
            if first["type"] == "extra_forbidden":
                message = f"{name}: unknown key (the replay's keys: " \
                          f"{', '.join(f.alias or n for n, f in ReplayKeys.model_fields.items())})"
            else:
                message = f"{name}: {describe(first)}" if name else describe(first)
            raise self.study.error(origin, message) from None


def _require(study: Study, config: Config) -> None:
    need = {"vibration": ("motor", "protocol", "vehicle"), "motor": ("motor", "protocol"),
            "bench": ("motor", "protocol", "bench")}[study.run]
    for table in need:
        if getattr(config, table) is None:
            raise study.error("study.config", f"a {study.run} study needs a [{table}] table "
                              f"(config files: {', '.join(study.config_names())})")
    if study.run == "bench" and config.protocol is not None and config.protocol.name != "step-load":
        raise study.error("study.config", "a bench study runs step-load, the configuration's "
                          f"protocol is {config.protocol.name!r}")


def resolve(study: Study) -> Plan:
    """Every task of ``study``; the first bad value is a ConfigError naming study file and key."""
    from bench.study.metrics import metric_names

    known = metric_names(study.run)
    for i, name in enumerate(study.section.metrics):
        if name not in known:
            close = [k for k in known if k.split(".")[0] == name.split(".")[0]][:6]
            raise study.error(f"study.metrics.{i}", f"{name!r} is not a metric of a {study.run} "
                              f"point{' (e.g. ' + ', '.join(close) + ')' if close else ''}; "
                              "docs/study.md lists them")
    resolver = _Resolver(study)
    points = design_points(study)
    pkg = package_version()
    tasks: list[Task] = []
    for index, point in enumerate(points):
        overrides = _origins(study, point)
        replay_part = [o for o in overrides if _is_replay_key(o[1])]
        if replay_part and study.run != "vibration":
            raise study.error(replay_part[0][0],
                              f"{replay_part[0][1]}: only a vibration study takes the replay's "
                              "road.*, torque.* and window.* keys")
        replay = resolver.replay(replay_part)
        config, texts = resolver.config([o for o in overrides if not _is_replay_key(o[1])])
        if index == 0:
            _require(study, config)
        tree = config.model_dump(mode="json")
        replay_dump = replay.model_dump(mode="json")
        motor_key = ""
        if study.run == "vibration":
            motor_key = _digest({"motor": {k: v for k, v in tree.items() if k != "vehicle"},
                                 "version": pkg})
        for seed in range(study.section.seeds):
            key = _digest({"run": study.run, "config": tree, "replay": replay_dump,
                           "seed": seed, "version": pkg})
            tasks.append(Task(index, seed, key, study.run, config, replay, texts, motor_key))
    return Plan(study, points, tasks, pkg)
