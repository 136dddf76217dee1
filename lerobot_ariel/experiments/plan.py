"""An experiment (configs/experiments/<name>.yaml) at a scale (scales.yaml), expanded into jobs.

Every job is one stock command line (``ariel-collect``, ``ariel-dataset merge``, ``lerobot-train``,
``ariel-finetune``, or the generalization evaluation) with its own folder under the sweep's output folder.
A job's folder name holds a hash of its settings, so experiments that need the same job share it (the
backward-controller experiment reads the limited-resets experiment's ARIEL runs), and a job whose settings
change is a new job rather than a silently reused old one.
"""

from __future__ import annotations

import hashlib
import json
import sys
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import yaml

from ..errors import ArielError
from ..tasks import TaskError, load_registry

POLICIES = ("prior", "target", "prior_demos", "demos", "scratch")
KINDS = ("online", "generalization", "backward")
SCALES_FILE = "scales.yaml"
STAGES = ("prior", "target_data", "demos", "train", "finetune", "generalization")  # a scale's own sections


class ExperimentError(ArielError):
    """An experiment file, scale or sweep folder that cannot be used; the message says what to fix."""


@dataclass
class MethodSpec:
    name: str
    label: str
    policy: str  # which offline policy (POLICIES) and hence which data the online phase starts from
    finetune: dict = field(default_factory=dict)  # ariel-finetune flags over the scale's
    # a section of the scale (scales.yaml) whose ariel-collect flags go over the scale's own for the data this
    # method's policy is trained on (the target's data or the demos; the prior data for prior and scratch), so
    # each scale sizes it: e.g. a larger oracle dataset
    data: str = ""
    # lerobot-train flags over the scale's for this method's offline policy (e.g. policy.num_critics: 10): the
    # method then trains a policy of its own, named after it. Or a str: a section of the scale holding those
    # flags, so each scale sizes them (e.g. image_train: the CNN's recipe on a CPU and on a GPU)
    train: dict | str = field(default_factory=dict)
    # the method the report subtracts (what this one adds over it, paired by seed): e.g. the CEM alone that
    # acts as this method does; "" is the experiment's cem_alone, when it has one
    baseline: str = ""


@dataclass
class ExperimentSpec:
    name: str
    title: str
    claim: str
    targets: list[str]
    seeds: list[int]
    methods: dict[str, MethodSpec]
    kind: str = "online"
    objects: list[str] = field(default_factory=list)  # generalization: the objects swapped in
    source: str = ""
    # a section of the scale whose ariel-finetune flags go over the scale's finetune section for every method of
    # the experiment (its protocol: trials, resets, evaluation); a method's own flags go over these
    protocol: str = ""
    # also run the prior policy with each prior task vector held fixed, per target and seed, on the protocol's
    # evaluation layouts: the report's "best prior skill in hindsight" row (prior_skills.py)
    best_prior_skill: bool = False
    # what one setting adds: {adds: "the TD advantage", with: <method>, without: <method>}, two methods that
    # differ in that setting only; the report pairs their runs by seed
    ingredients: list[dict] = field(default_factory=list)


@dataclass
class Job:
    key: str  # "<stage>/<name>-<hash>", also its folder under the sweep root
    stage: str  # collect | merge | train | finetune | generalization
    argv: list[str]
    deps: list[str] = field(default_factory=list)
    resume_argv: list[str] | None = None  # run instead of argv when the job's folder holds a partial run
    info: dict = field(default_factory=dict)  # what the report needs: experiment, method, target, seed, ...

    def folder(self, root: Path) -> Path:
        return root / self.key


def experiments_dir() -> Path:
    return Path(str(resources.files("lerobot_ariel.configs") / "experiments"))


def available() -> list[str]:
    return sorted(p.stem for p in experiments_dir().glob("*.yaml") if p.name != SCALES_FILE)


def load_experiment(name_or_path: str, registry_file: str | Path | None = None) -> ExperimentSpec:
    path = Path(name_or_path)
    if not path.suffix:
        path = experiments_dir() / f"{name_or_path}.yaml"
    if not path.exists():
        raise ExperimentError(f"no experiment {name_or_path!r}: give one of {', '.join(available())} or a YAML file")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        raise ExperimentError(f"{path} is not valid YAML: {str(e).splitlines()[0]}") from None
    where = f"experiment {path}"
    if not isinstance(data, dict):
        raise ExperimentError(f"{where}: expected a mapping with name, targets, seeds, methods")
    missing = [k for k in ("name", "targets", "seeds", "methods") if k not in data]
    if missing:
        raise ExperimentError(f"{where}: missing {', '.join(missing)}")
    kind = data.get("kind", "online")
    if kind not in KINDS:
        raise ExperimentError(f"{where}: kind must be one of {KINDS}, got {kind!r}")
    try:
        registry = load_registry(registry_file)
    except TaskError as e:
        raise ExperimentError(str(e)) from None
    for t in data["targets"]:
        try:
            task = registry.get(t)
        except TaskError as e:
            raise ExperimentError(f"{where}: target {t!r}: {e}") from None
        if task.direction != "forward":
            raise ExperimentError(f"{where}: target {t!r} is a backward task; name the forward one ({task.reverse})")
    if not data["seeds"] or not all(isinstance(s, int) for s in data["seeds"]):
        raise ExperimentError(f"{where}: seeds must be a list of integers")
    methods = {}
    for name, m in (data["methods"] or {}).items():
        if not isinstance(m, dict) or m.get("policy") not in POLICIES:
            raise ExperimentError(f"{where}: method {name!r} needs policy: one of {', '.join(POLICIES)}")
        unknown = [k for k in m if k not in ("label", "policy", "finetune", "data", "train", "baseline")]
        if unknown:
            raise ExperimentError(f"{where}: method {name!r} has unknown field {unknown[0]!r}")
        if not isinstance(m.get("finetune") or {}, dict):
            raise ExperimentError(f"{where}: method {name!r}: finetune must be a mapping of flags to values")
        if not isinstance(m.get("train") or {}, dict | str):
            raise ExperimentError(
                f"{where}: method {name!r}: train must be a mapping of lerobot-train flags to values, or name a "
                "section of the scale (scales.yaml) holding them"
            )
        if not isinstance(m.get("data", ""), str):
            raise ExperimentError(f"{where}: method {name!r}: data names a section of the scale (scales.yaml)")
        methods[name] = MethodSpec(
            name, m.get("label", name), m["policy"], dict(m.get("finetune") or {}), m.get("data", ""),
            m["train"] if isinstance(m.get("train"), str) else dict(m.get("train") or {}),
            str(m.get("baseline", "")),
        )  # fmt: skip
    for name, m in methods.items():
        if m.baseline and m.baseline not in methods:
            raise ExperimentError(f"{where}: method {name!r}: baseline {m.baseline!r} is not a method of it")
        b = methods.get(m.baseline)
        if b is not None and (b.policy, b.data, b.train) != (m.policy, m.data, m.train):
            # what the updates add is the method minus its CEM alone: from another offline policy the difference
            # holds what the offline training changed too (a method's own train flags start it elsewhere)
            raise ExperimentError(
                f"{where}: method {name!r}: baseline {m.baseline!r} starts from another offline policy; give it "
                f"the same policy, data and train as {name!r} (train: {m.train or {}})"
            )
    if not methods:
        raise ExperimentError(f"{where}: no methods")
    objects = list(data.get("objects") or [])
    for o in objects:
        if o not in registry.objects:
            raise ExperimentError(f"{where}: unknown object {o!r} (the registry has {', '.join(registry.objects)})")
    if not isinstance(data.get("protocol", ""), str):
        raise ExperimentError(f"{where}: protocol names a section of the scale (scales.yaml)")
    if not isinstance(data.get("best_prior_skill", False), bool):
        raise ExperimentError(f"{where}: best_prior_skill is true or false")
    if data.get("best_prior_skill") and kind == "generalization":
        raise ExperimentError(f"{where}: best_prior_skill is for online experiments (kind online or backward)")
    if kind == "generalization" and not objects:
        raise ExperimentError(f"{where}: a generalization experiment lists the objects to swap in (objects: [...])")
    ingredients = list(data.get("ingredients") or [])
    for item in ingredients:
        if not isinstance(item, dict) or set(item) != {"adds", "with", "without"}:
            raise ExperimentError(f"{where}: an ingredient is {{adds: <what>, with: <method>, without: <method>}}")
        for m in (item["with"], item["without"]):
            if m not in methods:
                raise ExperimentError(f"{where}: ingredient {item['adds']!r}: {m!r} is not a method of it")
    return ExperimentSpec(
        data["name"],
        data.get("title", data["name"]),
        " ".join(str(data.get("claim", "")).split()),
        list(data["targets"]),
        list(data["seeds"]),
        methods,
        kind,
        objects,
        str(path),
        data.get("protocol", ""),
        bool(data.get("best_prior_skill", False)),
        ingredients,
    )


def load_scale(scale: str, path: str | Path | None = None) -> dict:
    path = Path(path) if path else experiments_dir() / SCALES_FILE
    scales = yaml.safe_load(path.read_text())
    if scale not in scales:
        raise ExperimentError(f"no scale {scale!r} in {path}: give one of {', '.join(scales)}")
    out = {k: dict(v or {}) for k, v in scales[scale].items()}
    for stage in STAGES:
        out.setdefault(stage, {})
    return out


def _flags(settings: dict) -> list[str]:
    out = []
    for k, v in settings.items():
        if isinstance(v, bool):
            v = str(v).lower()
        elif isinstance(v, list):
            v = json.dumps(v)
        out.append(f"--{k}={v}")
    return out


def _key(stage: str, name: str, settings) -> str:
    digest = hashlib.sha256(json.dumps(settings, sort_keys=True, default=str).encode()).hexdigest()[:8]
    return f"{stage}/{name}-{digest}"


def _exe(name: str) -> str:
    return str(Path(sys.executable).with_name(name))


class Planner:
    """Jobs for experiments at one scale, under one sweep folder; shared jobs are planned once."""

    def __init__(self, root: Path, scale: dict, scale_name: str, registry_file: str | Path | None = None):
        self.root = Path(root)
        self.scale = scale
        self.scale_name = scale_name
        self.jobs: dict[str, Job] = {}
        # the user's registry file (--registry): its path and content join the settings hashes of the jobs
        # (only when given, so the bundled registry's job names stay as they are)
        self.registry_file = str(Path(registry_file).resolve()) if registry_file else None
        self.registry = load_registry(self.registry_file)
        self.registry_digest = (
            hashlib.sha256(Path(self.registry_file).read_bytes()).hexdigest()[:12] if self.registry_file else None
        )

    def add(self, job: Job) -> Job:
        return self.jobs.setdefault(job.key, job)

    # ---- data ----------------------------------------------------------------------------------
    def collect(self, name: str, settings: dict, tasks: str | None = None) -> Job:
        settings = {**settings, **({"tasks": tasks} if tasks else {})}
        if self.registry_file:
            settings["registry"] = self.registry_file
        key = _key(
            "data", name, {**settings, **({"registry_digest": self.registry_digest} if self.registry_file else {})}
        )
        root = self.root / key
        argv = [_exe("ariel-collect"), f"--dataset.root={root}", f"--dataset.repo_id=local/{name}", *_flags(settings)]
        return self.add(Job(key, "collect", argv, info={"dataset": str(root)}))

    def prior_data(self) -> Job:
        return self.collect("prior", self.scale["prior"])

    def _collect_base(self) -> dict:
        """The prior data's observation settings (state or images), so every dataset fits one policy."""
        keep = ("with_images", "align_yaw", "next_observations", "image_size", "steps", "workers")
        return {k: v for k, v in self.scale["prior"].items() if k in keep}

    def merged(self, name: str, parts: list[Job]) -> Job:
        key = _key("data", name, [p.key for p in parts])
        root = self.root / key
        roots = ",".join(p.info["dataset"] for p in parts)
        argv = [
            _exe("ariel-dataset"),
            "merge",
            f"--dataset.roots=[{roots}]",
            f"--output.root={root}",
            f"--output.repo_id=local/{name}",
        ]
        return self.add(Job(key, "merge", argv, deps=[p.key for p in parts], info={"dataset": str(root)}))

    # ---- offline -------------------------------------------------------------------------------
    def train(self, name: str, data: Job, extra_tasks: list[str] | None = None, over: dict | None = None) -> Job:
        settings = {**self.scale["train"], **(over or {})}
        recipe = settings.pop("config_path", None)
        flags = _flags(settings)
        if recipe:
            flags.insert(0, f"--config_path={Path(str(resources.files('lerobot_ariel.configs'))) / recipe}")
        if extra_tasks:
            flags.append(f"--policy.extra_tasks={json.dumps(extra_tasks)}")
        key = _key("offline", name, {"data": data.key, "flags": [recipe, settings, extra_tasks]})
        # two methods with one training (rlpd and rlpd_cpu differ online only) train once: the first name planned
        # or started on this folder keeps it
        key = self._same_training(key)
        if key in self.jobs:
            return self.jobs[key]
        out = self.root / key
        steps = settings.get("steps")
        argv = [
            _exe("lerobot-train"),
            *flags,
            f"--dataset.repo_id=local/{name}",
            f"--dataset.root={data.info['dataset']}",
            f"--output_dir={out}",
            "--wandb.enable=false",
            "--policy.push_to_hub=false",
            *([f"--save_freq={steps}"] if steps and "save_freq" not in settings else []),
        ]
        resume = [
            _exe("lerobot-train"),
            f"--config_path={out}/checkpoints/last/pretrained_model/train_config.json",
            "--resume=true",
        ]
        return self.add(
            Job(
                key,
                "train",
                argv,
                deps=[data.key],
                resume_argv=resume,
                info={
                    "policy": str(out / "checkpoints" / "last" / "pretrained_model"),
                    "dataset": data.info["dataset"],
                },
            )
        )

    def _same_training(self, key: str) -> str:
        """The key of a training identical to ``key``'s (the same data and flags, so the same digest) planned or
        started under another name, by this command or an earlier one on this folder; else ``key``."""
        digest = key.rsplit("-", 1)[1]
        planned = [k for k, j in self.jobs.items() if j.stage == "train" and k.endswith(f"-{digest}")]
        if planned:
            return planned[0]
        started = sorted(p.name for p in (self.root / "offline").glob(f"*-{digest}") if p.is_dir())
        return key if not started or key.split("/", 1)[1] in started else f"offline/{started[0]}"

    def offline_policy(
        self, kind: str, target: str, targets: list[str], data: str = "", train: tuple[str, dict] | None = None
    ) -> tuple[Job, Job | None, Job | None]:
        """(the offline policy's job, the data replayed online or None, the demos or None); ``data`` names the scale's
        section whose collection settings go over the scale's own (MethodSpec.data), and joins the jobs' names;
        ``train`` (a method's name, its lerobot-train flags) trains a policy of the method's own on that data."""
        over = self._data_section(data) if data else {}
        if train and isinstance(train[1], str):
            train = (train[0], self._data_section(train[1], "train"))
        tag_train, train_over = (f"_{train[0]}", train[1]) if train and train[1] else ("", None)

        def settings(base: dict) -> tuple[dict, str]:
            # a section that changes nothing at this scale shares the plain jobs
            changed = {**base, **over} != base
            return {**base, **over}, (f"_{data}" if changed else "")

        if kind in ("prior", "scratch"):
            # one policy for every target of the experiment: each target's two task strings reserved
            extra = [self.registry.get(n).description for t in targets for n in (t, self.registry.get(t).reverse)]
            flags, tag = settings(self.scale["prior"])
            prior = self.collect(f"prior{tag}", flags)
            policy = self.train(f"prior{tag}{tag_train}", prior, extra, train_over)
            return policy, (None if kind == "scratch" else prior), None
        if kind == "target":
            flags, tag = settings({**self._collect_base(), **self.scale["target_data"]})
            collected = self.collect(f"target_{target}{tag}", flags, tasks=target)
            return self.train(f"target_{target}{tag}{tag_train}", collected, over=train_over), collected, None
        flags, tag = settings({**self._collect_base(), **self.scale["demos"]})
        demos = self.collect(f"demos_{target}{tag}", flags, tasks=target)
        if kind == "demos":
            return self.train(f"demos_{target}{tag}{tag_train}", demos, over=train_over), demos, demos
        merged = self.merged(f"prior_demos_{target}{tag}", [self.prior_data(), demos])
        return self.train(f"prior_demos_{target}{tag}{tag_train}", merged, over=train_over), merged, demos

    def _data_section(self, section: str, what: str = "data") -> dict:
        if not isinstance(self.scale.get(section), dict) or section in STAGES:
            raise ExperimentError(
                f"{what}: {section!r} is no section of scale {self.scale_name!r}: add it to the scales file, with "
                "the flags to change"
            )
        return self.scale[section]

    # ---- online --------------------------------------------------------------------------------
    def finetune(self, exp: ExperimentSpec, method: MethodSpec, target: str, seed: int) -> Job:
        try:
            policy, data, demos = self.offline_policy(method.policy, target, exp.targets, method.data,
                                                      (method.name, method.train))  # fmt: skip
        except ExperimentError as e:
            raise ExperimentError(f"experiment {exp.name!r}, method {method.name!r}: {e}") from None
        settings = {**self._protocol(exp), **method.finetune, "seed": seed}
        use_demos = bool(settings.pop("demos", False))
        # every run keeps a checkpoint at the generalization trials (runs are shared between experiments; a
        # checkpoint is written at every evaluation anyway, so this adds only the trials between those)
        every = int(settings.get("eval_every", 40))
        extra = sorted({t for t in self.scale["generalization"].get("trials", []) if t % every})
        if extra:
            settings["save_at"] = extra
        if self.registry_file:
            settings["env.registry"] = self.registry_file
            settings["registry_digest"] = self.registry_digest  # popped below: part of the key, not a flag
        digest = settings.pop("registry_digest", None)
        from ..online.config import PRESETS  # lerobot's configs: loaded only when a run is planned

        key = _key(
            "runs",
            f"{method.name}_{target}_seed{seed}",
            {
                "policy": policy.key,
                "data": data.key if data else None,
                "settings": settings,
                # what the preset sets where a flag does not: a run made before a default changed is not reused
                "preset": PRESETS.get(str(settings.get("preset", "default"))),
                "demos": demos.key if (use_demos and demos) else None,
                **({"registry": digest} if digest else {}),
            },
        )
        out = self.root / key
        argv = [
            _exe("ariel-finetune"),
            f"--policy.path={policy.info['policy']}",
            "--env.type=ariel_widowx",
            f"--env.task={target}",
            f"--output_dir={out}",
            "--resume=true",
            *_flags(settings),
        ]
        if data is not None:
            argv.append(f"--prior.root={data.info['dataset']}")
        if use_demos and demos is not None:
            argv.append(f"--demos.root={demos.info['dataset']}")
        deps = [policy.key] + ([data.key] if data else []) + ([demos.key] if use_demos and demos else [])
        return self.add(
            Job(
                key,
                "finetune",
                argv,
                deps=sorted(set(deps)),
                info={"run": str(out), "method": method.name, "target": target, "seed": seed},
            )
        )

    def _protocol(self, exp: ExperimentSpec) -> dict:
        """The scale's ariel-finetune flags with the experiment's protocol section over them."""
        protocol = {}
        if exp.protocol:
            try:
                protocol = self._data_section(exp.protocol, "protocol")
            except ExperimentError as e:
                raise ExperimentError(f"experiment {exp.name!r}: {e}") from None
        return {**self.scale["finetune"], **protocol}

    def prior_skills(self, exp: ExperimentSpec, target: str, seed: int) -> Job:
        """The shared prior policy with every prior task vector held fixed on ``target`` (each in its own
        direction), on the evaluation layouts and episodes of the experiment's runs of that seed."""
        policy, data, _ = self.offline_policy("prior", target, exp.targets)
        protocol = self._protocol(exp)
        settings = {
            "episodes": int(protocol.get("eval_episodes", 20)),
            "trajectory_length": int(protocol.get("trajectory_length", 40)),
            "seed": seed,
            "vectors": "own",
        }
        mine = {"registry": self.registry_digest} if self.registry_file else {}
        key = _key("prior_skills", f"{target}_seed{seed}", {"policy": policy.key, "settings": settings, **mine})
        out = self.root / key
        argv = [
            sys.executable,
            "-m",
            "lerobot_ariel.experiments.prior_skills",
            f"--policy={policy.info['policy']}",
            f"--prior={data.info['dataset']}",
            f"--task={target}",
            *[f"--{k}={v}" for k, v in settings.items()],
            f"--json={out / 'prior_skills.json'}",
            *([f"--registry={self.registry_file}"] if self.registry_file else []),
        ]
        info = {"result": str(out / "prior_skills.json"), "method": "best_prior_skill", "target": target, "seed": seed}
        return self.add(Job(key, "prior_skills", argv, deps=sorted({policy.key, data.key}), info=info))

    def generalization(self, exp: ExperimentSpec, run: Job) -> Job:
        g = self.scale["generalization"]
        settings = {"trials": list(g.get("trials", [])), "episodes": g.get("episodes", 20), "objects": exp.objects}
        key = _key("generalization", Path(run.key).name, {"run": run.key, **settings})
        out = self.root / key
        argv = [
            sys.executable,
            "-m",
            "lerobot_ariel.experiments.generalization",
            f"--run={run.info['run']}",
            f"--out={out}",
            f"--trials={','.join(map(str, settings['trials']))}",
            f"--objects={','.join(exp.objects)}",
            f"--episodes={settings['episodes']}",
            f"--seed={run.info['seed']}",
            *([f"--registry={self.registry_file}"] if self.registry_file else []),
        ]
        return self.add(Job(key, "generalization", argv, deps=[run.key], info={**run.info, "result": str(out)}))

    def plan(self, exp: ExperimentSpec) -> list[Job]:
        """Every job ``exp`` needs (their dependencies included), in an order that runs dependencies first."""
        wanted = []
        if exp.best_prior_skill:  # first: minutes each, and every run's figures are read beside them
            wanted += [self.prior_skills(exp, t, s) for t in exp.targets for s in exp.seeds]
        for method in exp.methods.values():
            for target in exp.targets:
                for seed in exp.seeds:
                    run = self.finetune(exp, method, target, seed)
                    wanted.append(self.generalization(exp, run) if exp.kind == "generalization" else run)
        return self.closure(wanted)

    def closure(self, wanted: list[Job]) -> list[Job]:
        order, seen = [], set()

        def visit(job: Job) -> None:
            if job.key in seen:
                return
            seen.add(job.key)
            for d in job.deps:
                visit(self.jobs[d])
            order.append(job)

        for job in wanted:
            visit(job)
        return order
