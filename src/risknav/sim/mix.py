"""Scenario distributions for training, and the train / validation / test split (docs/design.md).

A :class:`ScenarioMix` is a weighted list of sources: fixed scenarios (registered names, TOML files or
records) and generated rooms (a preset of :data:`GENERATOR_PRESETS` over base
:class:`~risknav.sim.generator.GeneratorParams`). ``CrowdNavEnv(scenario=mix)`` draws each episode's
world from it with the env's own ``np_random``.

The split: the test suites (``paper``, ``v1``, ``social``: every layout and every replayed recording they
use) are only evaluated; validation (checkpoint selection) uses generated rooms seeded from
``VALIDATION_SEED`` and training scenarios on validation seeds; training draws generated rooms with seeds
below ``VALIDATION_SEED``, so no validation room is ever trained on. :func:`check_held_out` refuses a
scenario that breaks the split.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path

import numpy as np

from risknav.config import EVALUATION_SEED, VALIDATION_SEED, ConfigError
from risknav.sim.generator import (
    GENERATOR_PRESETS,
    GeneratorParams,
    generated_scenario,
    preset_params,
    room_prefix,
)
from risknav.sim.scenario import ReplaySpec, Scenario
from risknav.sim.scenarios import SCENARIO_DIR, SUITES, get_scenario

TRAINING_ROOM_SEEDS = (0, VALIDATION_SEED)
"""Generated rooms drawn for training have seeds in ``[0, VALIDATION_SEED)``."""


@dataclass(frozen=True)
class MixEntry:
    """One source of a mix: a fixed ``scenario``, or rooms generated from ``params`` (``prefix-seed``)."""

    label: str
    weight: float
    scenario: Scenario | None = None
    params: GeneratorParams | None = None
    prefix: str = "gen"

    def draw(self, rng: np.random.Generator) -> Scenario:
        if self.scenario is not None:
            return self.scenario
        assert self.params is not None
        return generated_scenario(int(rng.integers(*TRAINING_ROOM_SEEDS)), self.params, self.prefix)


def check_weights(weights: Sequence[float], what: str) -> None:
    """Scenario weights: each >= 0 (NaN is not), with a positive sum; else a :class:`ConfigError`."""
    if not all(w >= 0 for w in weights) or sum(weights) <= 0:
        raise ConfigError(f"{what} must be >= 0 with a positive sum, got {list(weights)}")


@dataclass(frozen=True)
class ScenarioMix:
    """A weighted distribution of scenarios; :meth:`draw` picks one per episode."""

    entries: tuple[MixEntry, ...]

    def __post_init__(self) -> None:
        if not self.entries:
            raise ConfigError("a scenario mix needs at least one entry")
        check_weights([e.weight for e in self.entries], "scenario weights")

    @classmethod
    def from_names(
        cls,
        names: Sequence[str | Scenario],
        weights: Sequence[float] | None = None,
        generator: GeneratorParams | None = None,
    ) -> ScenarioMix:
        """A mix of registered names, TOML paths, records or generator presets (``"generated"``, ...);
        equal weights unless given. Test-suite scenarios are refused (:func:`check_held_out`)."""
        if weights is not None and len(weights) not in (0, len(names)):
            raise ConfigError(f"{len(weights)} scenario weights for {len(names)} scenarios")
        w = list(weights) if weights else [1.0] * len(names)
        entries = []
        for name, weight in zip(names, w, strict=True):
            if isinstance(name, str) and name in GENERATOR_PRESETS:
                params = preset_params(name, generator)
                check_generator_held_out(params, f"training source '{name}'")
                entries.append(MixEntry(name, float(weight), params=params, prefix=room_prefix(name)))
            else:
                scenario = get_scenario(name)
                check_held_out(scenario, "training")
                entries.append(MixEntry(scenario.name, float(weight), scenario=scenario))
        return cls(tuple(entries))

    @property
    def probabilities(self) -> tuple[float, ...]:
        total = sum(e.weight for e in self.entries)
        return tuple(e.weight / total for e in self.entries)

    def reweighted(self, weights: Sequence[float]) -> ScenarioMix:
        """The same sources with new weights (a curriculum's next phase); one weight per entry."""
        if len(weights) != len(self.entries):
            raise ConfigError(f"{len(weights)} weights for a mix of {len(self.entries)} sources")
        pairs = zip(self.entries, weights, strict=True)
        return ScenarioMix(tuple(replace(e, weight=float(w)) for e, w in pairs))

    def draw(self, rng: np.random.Generator) -> Scenario:
        """One episode's scenario: an entry by weight (one uniform draw), then, for a generated entry, a
        room seed (one integer draw)."""
        cumulative = np.cumsum([e.weight for e in self.entries])
        i = int(np.searchsorted(cumulative, rng.random() * cumulative[-1], side="right"))
        return self.entries[min(i, len(self.entries) - 1)].draw(rng)

    def preview(self) -> Scenario:
        """A representative scenario (the first entry's, a generated one from seed 0) to build an env."""
        return self.entries[0].draw(np.random.default_rng(0))


# ------------------------------------------------------------------------------------------ validation
def validation_rooms(
    preset: str, rooms: int, generator: GeneratorParams | None = None, seed: int = VALIDATION_SEED
) -> list[Scenario]:
    """The fixed validation rooms of a preset: seeds ``seed .. seed + rooms - 1`` (``seed`` from
    ``VALIDATION_SEED``, the rooms below ``EVALUATION_SEED``; another ``seed`` is a block of rooms that a
    selection from ``VALIDATION_SEED`` has not seen)."""
    check_validation_seeds(seed, rooms, "validation rooms")
    params = preset_params(preset, generator)
    return [generated_scenario(seed + i, params, room_prefix(preset)) for i in range(rooms)]


def check_validation_seeds(seed: int, count: int, what: str) -> None:
    """``count`` seeds from ``seed`` must lie among the validation seeds, ``[VALIDATION_SEED,
    EVALUATION_SEED)``: never a training or an evaluation seed."""
    if not VALIDATION_SEED <= seed <= EVALUATION_SEED or not 0 <= count <= EVALUATION_SEED - seed:
        raise ConfigError(
            f"{what}: {count} seeds from {seed} must lie in [{VALIDATION_SEED}, {EVALUATION_SEED}) "
            "(validation seeds)"
        )


def validation_set(
    names: Sequence[str], rooms: int, generator: GeneratorParams | None = None, seed: int = VALIDATION_SEED
) -> list[tuple[str, Scenario]]:
    """Expand validation names to ``(group, scenario)`` pairs: a generator preset becomes its ``rooms``
    validation rooms from ``seed`` (group = the preset), any other name its scenario (group = its name).
    Every scenario is checked to be held out from the test suites."""
    out: list[tuple[str, Scenario]] = []
    for name in names:
        if name in GENERATOR_PRESETS:
            check_generator_held_out(preset_params(name, generator), f"validation source '{name}'")
            out += [(name, s) for s in validation_rooms(name, rooms, generator, seed)]
        else:
            scenario = get_scenario(name)
            check_held_out(scenario, "validation")
            out.append((scenario.name, scenario))
    if not out:
        raise ConfigError("the validation set is empty")
    return out


# ---------------------------------------------------------------------------------------- the test split
def suite_membership() -> dict[str, str]:
    """Every test scenario's name and its suite."""
    return {name: suite for suite, names in SUITES.items() for name in names}


@lru_cache(maxsize=1)
def _test_records() -> dict[Scenario, str]:
    """Every test scenario as a record with its name, description and source blanked, for finding copies."""
    return {_anonymous(get_scenario(name)): name for name in suite_membership()}


@lru_cache(maxsize=1)
def _test_files() -> frozenset[str]:
    """The shipped TOML files of the test suites and every recording a test scenario replays (resolved)."""
    files = {str((SCENARIO_DIR / f"{name}.toml").resolve()) for name in suite_membership()}
    for name in suite_membership():
        replay = get_scenario(name).replay
        if replay is not None:
            files.add(str(replay.path().resolve()))
    return frozenset(files)


@lru_cache(maxsize=1)
def _test_replay_digests() -> frozenset[str]:
    digests = set()
    for name in suite_membership():
        replay = get_scenario(name).replay
        if replay is not None:
            digests.add(_digest(replay.path()))
    return frozenset(digests)


@lru_cache(maxsize=64)
def _digest_cached(path: str, mtime_ns: int) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _digest(path: Path) -> str:
    resolved = path.resolve()
    return _digest_cached(str(resolved), resolved.stat().st_mtime_ns)


def _anonymous(s: Scenario) -> Scenario:
    return replace(s, name="", description="", source="")


def check_held_out(scenario: Scenario, role: str) -> None:
    """Refuse (:class:`ConfigError`) a ``role`` ("training", "validation") scenario that belongs to a test
    suite: by name, by its file, as a renamed copy of a test record, or replaying a test recording."""
    tests = suite_membership()
    why = ""
    if scenario.name in tests:
        why = f"is in the '{tests[scenario.name]}' test suite"
    elif scenario.source and str(Path(scenario.source).resolve()) in _test_files():
        why = "is read from a test-suite file"
    elif _anonymous(scenario) in _test_records():
        why = f"is a copy of the test scenario '{_test_records()[_anonymous(scenario)]}'"
    elif scenario.replay is not None and _replays_test_file(scenario.replay):
        why = f"replays '{scenario.replay.file}', a recording of the test suites"
    if why:
        raise ConfigError(
            f"{role} scenario '{scenario.name}' {why}: test scenarios are only evaluated, never trained or "
            "selected on (docs/design.md, 'Training across crowds')"
        )


def check_generator_held_out(params: GeneratorParams, where: str) -> None:
    """Refuse generator settings that would replay a recording of the test suites."""
    for file in params.replay_files:
        if _replays_test_file(ReplaySpec(file=file)):
            raise ConfigError(
                f"{where}: replay file '{file}' is replayed by a test scenario; generated rooms may only "
                "replay training recordings (e.g. ethucy/crowds_zara02.txt, ethucy/uni_examples.txt)"
            )


def _replays_test_file(replay: ReplaySpec) -> bool:
    path = replay.path()
    if str(path.resolve()) in _test_files():
        return True
    if not path.is_file():
        raise ConfigError(f"replay file not found: {path}")
    return _digest(path) in _test_replay_digests()
