"""``johnnie-bench sweep``: the experiment the paper could not run — how fast can each controller walk
as the loop's delays change?

A sweep file (TOML, e.g. ``bench/experiments/sweeps/paper.toml``) lists the controllers, the delay settings (host
computation latency, bus bit rate, orientation sensor bandwidth) and the gaits (commanded speed with its step length).
Every combination is one :mod:`bench.experiments.walk_trial` in its own worker process (``--jobs``, default 2: both
cores), or one task reserving one CPU on a Ray cluster (:mod:`bench.experiments.cluster`); per setting and controller
the result is the highest speed that walked. Output: a table on stdout, and ``sweep.json`` (every trial) and
``sweep.png`` (highest stable speed per setting) in ``--out``.

An optional ``[expect]`` table names, per controller, the speed [km/h] up to which every gait must walk in every
setting (e.g. ``impedance = 2.4``): a trial at or below it that did not walk is a failure (exit 1, and a
``<failure>`` in ``--junit``).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from bench.experiments.cluster import ClusterSpec, Task, TaskEvent, run_tasks
from bench.experiments.junit import JUnitCase
from bench.experiments.walk_trial import DISTANCE_SHARE, TrialResult, TrialSettings, km_h, run_trial
from bench.toml_config import ConfigError, load_toml, number, table
from bench.toml_config import integer as _integer

SWEEP_DIR = Path(__file__).resolve().parent / "sweeps"
CONTROLLERS = ("impedance", "computed-torque")

SCHEMA = {
    "type": "object",
    "additionalProperties": False,
    "required": ["name", "controllers", "setting", "gait"],
    "properties": {
        "name": {"type": "string", "minLength": 1},
        "description": {"type": "string"},
        "n_steps": _integer(1, 100, "steps per trial"),
        "seed": _integer(0, 2**32 - 1, "noise seed"),
        "controllers": {
            "type": "array",
            "minItems": 1,
            "uniqueItems": True,
            "items": {"enum": list(CONTROLLERS)},
        },
        "expect": table({c: number(0, 7.2, f"{c}: walks every gait up to this speed [km/h]") for c in CONTROLLERS}),
        "setting": {
            "type": "array",
            "minItems": 1,
            "items": table(
                {
                    "label": {"type": "string", "minLength": 1},
                    "compute_ms": number(0, 40, "host computation latency [ms]"),
                    "bitrate": _integer(125_000, 1_000_000, "bit rate of every bus [bit/s]"),
                    "gyro_hz": number(5, 1000, "orientation sensor bandwidth [Hz]"),
                },
                ("label",),
            ),
        },
        "gait": {
            "type": "array",
            "minItems": 1,
            "items": table(
                {
                    "speed": number(0.05, 2.0, "commanded speed [m/s]"),
                    "step_length": number(0.05, 1.0, "step length [m]"),
                    "impedance": table(
                        {
                            "multibody_zmp": {"type": "boolean", "description": "the multibody COG correction"},
                            "hold_swing": {"type": "boolean", "description": "the swing leg held on its path"},
                        }
                    ),
                },
                ("speed", "step_length"),
            ),
        },
    },
}


@dataclass(frozen=True)
class Setting:
    label: str
    compute_ms: float = 0.0
    bitrate: int = 1_000_000
    gyro_hz: float = 85.0


@dataclass(frozen=True, order=True)
class Gait:
    """A commanded speed [m/s] with its step length [m] and the gait options the impedance controller walks it
    with (computed torque has none)."""

    speed: float
    step_length: float
    impedance: tuple[tuple[str, bool], ...] = ()


@dataclass(frozen=True)
class Sweep:
    name: str
    controllers: tuple[str, ...]
    settings: tuple[Setting, ...]
    gaits: tuple[Gait, ...]  # slowest first
    n_steps: int = 6
    seed: int = 1
    expect_kmh: dict[str, float] = field(default_factory=dict)  # controller -> walks every gait up to this

    def trials(self) -> list[tuple[Setting, TrialSettings]]:
        return [(s, self._trial(s, c, g)) for s in self.settings for c in self.controllers for g in self.gaits]

    def _trial(self, s: Setting, controller: str, g: Gait) -> TrialSettings:
        options = g.impedance if controller == "impedance" else ()
        return TrialSettings(
            controller, g.speed, g.step_length, self.n_steps, s.compute_ms, s.bitrate, s.gyro_hz, self.seed, options
        )


def load(path: Path) -> Sweep:
    raw, _ = load_toml(path, SCHEMA)
    labels = [s["label"] for s in raw["setting"]]
    if len(set(labels)) != len(labels):
        raise ConfigError(f"{Path(path).name}: setting: labels must differ, got {labels}")
    unused = sorted(set(raw.get("expect", {})) - set(raw["controllers"]))
    if unused:
        raise ConfigError(f"{Path(path).name}: expect.{unused[0]}: not one of the sweep's controllers")
    return Sweep(
        name=raw["name"],
        controllers=tuple(raw["controllers"]),
        settings=tuple(Setting(**s) for s in raw["setting"]),
        gaits=tuple(sorted(_gait(g) for g in raw["gait"])),
        n_steps=raw.get("n_steps", 6),
        seed=raw.get("seed", 1),
        expect_kmh=raw.get("expect", {}),
    )


def _gait(raw: dict) -> Gait:
    return Gait(raw["speed"], raw["step_length"], tuple(sorted(raw.get("impedance", {}).items())))


def trial_key(setting: Setting, trial: TrialSettings) -> str:
    return f"{setting.label}/{trial.controller}/{trial.speed:g}"


@dataclass
class SweepResult:
    results: list[tuple[Setting, TrialResult]]  # in the sweep's order; a Ctrl-C leaves out what did not finish
    errors: dict[str, str] = field(default_factory=dict)  # trial key -> why it has no result
    interrupted: bool = False


def run_sweep(
    sweep: Sweep,
    jobs: int,
    on_result: Callable[[int, int, Setting, TrialResult], None] | None = None,
    cluster: ClusterSpec | None = None,
    on_event: Callable[[TaskEvent], None] | None = None,
) -> SweepResult:
    """Every trial, each in a worker process (``jobs`` at a time) or a Ray task of one CPU; results in the sweep's
    order."""
    trials = sweep.trials()
    tasks = [Task(trial_key(s, t), run_trial, t, 1.0) for s, t in trials]
    setting_of = {task.key: s for task, (s, _) in zip(tasks, trials, strict=True)}
    finished = 0

    def listen(event: TaskEvent) -> None:
        nonlocal finished
        if event.kind == "finished" and event.result is not None and event.result.value is not None:
            finished += 1
            if on_result is not None:
                on_result(finished, len(trials), setting_of[event.key], event.result.value)
        if on_event is not None:
            on_event(event)

    batch = run_tasks(tasks, cluster or ClusterSpec(), jobs, listen)
    results = [(setting_of[t.key], batch.results[t.key].value) for t in tasks if batch.results[t.key].value is not None]
    errors = {t.key: r.error for t in tasks if (r := batch.results[t.key]).value is None and not r.cancelled}
    return SweepResult(results, errors, batch.interrupted)


def why_not(sweep: Sweep, result: TrialResult) -> str:
    """Why a trial fails the sweep's expectation (empty if it meets it or there is none)."""
    s = result.settings
    expected = sweep.expect_kmh.get(s.controller)
    if expected is None or km_h(s.speed) > expected + 1e-9 or result.walked:
        return ""
    what = (
        f"fell after {result.distance:.2f} of {result.planned:.2f} m"
        if result.fell
        else (f"went {result.distance:.2f} of {result.planned:.2f} m (less than {DISTANCE_SHARE:.0%})")
    )
    return f"{what}; the sweep expects {s.controller} to walk every gait up to {expected:g} km/h"


def junit_cases(sweep: Sweep, outcome: SweepResult) -> list[JUnitCase]:
    cases = []
    for setting, result in outcome.results:
        s = result.settings
        verdict = "walked" if result.walked else ("fell" if result.fell else "too short")
        cases.append(
            JUnitCase(
                f"{setting.label}: {s.controller} {km_h(s.speed):g} km/h",
                result.wall_s,
                failure=why_not(sweep, result),
                properties={
                    "verdict": verdict,
                    "distance_m": f"{result.distance:.3f}",
                    "planned_m": f"{result.planned:.3f}",
                },
            )
        )
    cases += [JUnitCase(key, error=error) for key, error in outcome.errors.items()]
    return cases


def highest_stable(sweep: Sweep, results: list[tuple[Setting, TrialResult]]) -> dict[tuple[str, str], float | None]:
    """Per (setting label, controller): the highest speed [m/s] up to which every slower gait walked too."""
    best: dict[tuple[str, str], float | None] = {}
    for setting in sweep.settings:
        for controller in sweep.controllers:
            runs = sorted(
                (r.settings.speed, r.walked)
                for s, r in results
                if s.label == setting.label and r.settings.controller == controller
            )
            speed = None
            for v, walked in runs:
                if not walked:
                    break
                speed = v
            best[(setting.label, controller)] = speed
    return best


def format_table(sweep: Sweep, best: dict[tuple[str, str], float | None]) -> str:
    """Markdown: one row per setting, the highest stable speed per controller [km/h]."""
    head = "| setting | compute ms | bit rate | gyro Hz | " + " | ".join(f"{c} km/h" for c in sweep.controllers) + " |"
    lines = [head, "|" + " --- |" * (4 + len(sweep.controllers))]
    for s in sweep.settings:
        cells = []
        for c in sweep.controllers:
            v = best[(s.label, c)]
            cells.append("none" if v is None else f"{km_h(v):.1f}")
        row = f"| {s.label} | {s.compute_ms:g} | {s.bitrate / 1e3:g} k | {s.gyro_hz:g} | " + " | ".join(cells) + " |"
        lines.append(row)
    return "\n".join(lines)


def write_outputs(sweep: Sweep, results: list[tuple[Setting, TrialResult]], out: Path) -> tuple[Path, Path]:
    """sweep.json (every trial) and sweep.png (highest stable speed per setting and controller)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    data = out / "sweep.json"
    data.write_text(json.dumps([{"setting": s.label} | r.record() for s, r in results], indent=1))
    best = highest_stable(sweep, results)
    fig, ax = plt.subplots(figsize=(7, 3.5))
    width = 0.8 / len(sweep.controllers)
    for k, c in enumerate(sweep.controllers):
        xs = [i + k * width for i in range(len(sweep.settings))]
        ax.bar(xs, [km_h(best[(s.label, c)] or 0.0) for s in sweep.settings], width, label=c)
    ax.set_xticks([i + 0.4 - width / 2 for i in range(len(sweep.settings))], [s.label for s in sweep.settings])
    ax.set_ylabel("highest stable speed [km/h]")
    ax.set_title(f"sweep {sweep.name}: {sweep.n_steps} steps per trial, noise and friction on")
    ax.legend()
    fig.tight_layout()
    plot = out / "sweep.png"
    fig.savefig(plot, dpi=100)
    plt.close(fig)
    return data, plot
