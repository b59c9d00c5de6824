"""``replay``: recorded pedestrians (ETH/UCY trajectory files) replayed as a scene (SPEC 3.6).

A recording is a text file of rows ``frame pedestrian_id x_m y_m`` (tab, space or comma separated; ``#``
starts a comment, and a first line without a number is a header); recording time is
``frame / frames_per_s`` s, 25 by default (the ETH/UCY files advance 10 frames per 0.4 s, i.e. 2.5 Hz).
A pedestrian exists from its first to its last recorded frame, its position linearly interpolated in
between.

One episode replays a time window of the recording in the arena: arena time ``t`` is recording time
``start_s + t * time_scale`` and an arena position is ``(recorded - center) * space_scale``.
:func:`replay_episode` works out, at every control time of the episode, who is *present* (alive, its
disc inside the arena), leaves out those near the robot's start or the goal when the episode begins,
and gives each visit an obstacle slot; a slot that has been free for a control step is reused, so the
world allocates about as many slots as the most pedestrians present at once. A slot with nobody present
is parked far outside the arena and marked inactive. Each control period a present pedestrian asks for
the velocity that lands it exactly on its recorded position at the end of the period; one that a wall of
the room held back (the recording walked through the wall; the arena's own walls never do, as a present
disc is inside them) walks on at its recorded pace and makes up the lag at most half as fast again (plus
0.05 m/s) rather than leaping back onto its track. One that enters is placed at its recorded point.
Replayed pedestrians ignore the robot.

Tracks and schedule are flat read-only numpy arrays, shared between copies of the model; the per-step
work is one numba kernel over the slots (two binary searches each).
"""

from __future__ import annotations

import copy
import heapq
import math
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from risknav.config import ConfigError
from risknav.sim.crowd.base import CrowdModel, CrowdState, IntArray
from risknav.sim.scenario import REPLAY_FRAMES_PER_S
from risknav.types import FloatArray

FRAMES_PER_S = REPLAY_FRAMES_PER_S  # recording time = frame / 25 s unless a recording says otherwise
EXCLUDE_RADIUS_M = 0.3  # SPEC 3.6: pedestrians this near the robot's start or the goal are left out
PARK_ORIGIN_M = 1.0e4  # parked slot i waits at (PARK_ORIGIN_M + PARK_SPACING_M * i, PARK_ORIGIN_M)
PARK_SPACING_M = 10.0
# A pedestrian a wall of the room held back (the recording walked through it) makes up the lag at most
# this much faster than its recorded pace: the fraction of that pace plus a floor
CATCH_UP_FRACTION = 0.5
CATCH_UP_MPS = 0.05


def _frozen(a: Any, dtype: Any) -> Any:
    """A read-only C-contiguous copy (shared, never written, by copies of a model)."""
    out = np.array(a, dtype=dtype, order="C", copy=True)
    out.flags.writeable = False
    return out


# ------------------------------------------------------------------------------------------ recording
@dataclass(frozen=True, eq=False)
class Recording:
    """Parsed trajectories, sorted by pedestrian id then time; all arrays read-only.

    Pedestrian ``p`` (id ``ids[p]``) owns rows ``offsets[p]:offsets[p + 1]`` of ``t`` (recording time,
    s, strictly increasing per pedestrian) and ``xy`` (recorded position, m).
    """

    path: str
    ids: FloatArray
    offsets: IntArray
    t: FloatArray
    xy: FloatArray

    @property
    def n_pedestrians(self) -> int:
        return int(self.ids.shape[0])

    @property
    def t_first(self) -> FloatArray:
        return self.t[self.offsets[:-1]]  # type: ignore[no-any-return]

    @property
    def t_last(self) -> FloatArray:
        return self.t[self.offsets[1:] - 1]  # type: ignore[no-any-return]

    @property
    def t_start_s(self) -> float:
        return float(self.t.min())

    @property
    def t_end_s(self) -> float:
        return float(self.t.max())

    @property
    def bbox(self) -> tuple[float, float, float, float]:
        """``(x_min, y_min, x_max, y_max)`` of every recorded point (m)."""
        lo, hi = self.xy.min(axis=0), self.xy.max(axis=0)
        return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])

    @property
    def bbox_center(self) -> tuple[float, float]:
        x0, y0, x1, y1 = self.bbox
        return 0.5 * (x0 + x1), 0.5 * (y0 + y1)


_CACHE: dict[tuple[str, float], tuple[int, int, Recording]] = {}


def load_recording(path: str | os.PathLike[str], frames_per_s: float = FRAMES_PER_S) -> Recording:
    """Parse a trajectory file (cached per resolved path, frame rate, modification time and size).

    Blank lines and ``#`` comments are skipped, and so is a first line without a number (a header); every
    other line must hold four finite numbers. Any problem raises :class:`~risknav.config.ConfigError`
    with one line naming the file (and the line, for a bad row).
    """
    name = str(path)
    if not (math.isfinite(frames_per_s) and frames_per_s > 0):
        raise ConfigError(f"{name}: frames_per_s must be a positive number, got {frames_per_s}")
    p = Path(path)
    try:
        resolved = str(p.resolve())
        st = p.stat()
    except FileNotFoundError:
        raise ConfigError(f"{name}: replay file not found") from None
    except OSError as exc:
        raise ConfigError(f"{name}: cannot read replay file ({exc.strerror or exc})") from None
    hit = _CACHE.get((resolved, frames_per_s))
    if hit is not None and hit[0] == st.st_mtime_ns and hit[1] == st.st_size:
        return hit[2]
    try:
        text = p.read_bytes().decode("utf-8-sig")  # a byte-order mark is fine
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{name}: replay file is not UTF-8 text (bad byte at offset {exc.start})") from None
    except OSError as exc:
        raise ConfigError(f"{name}: cannot read replay file ({exc.strerror or exc})") from None
    rec = parse_recording(text, name, frames_per_s)
    _CACHE[(resolved, frames_per_s)] = (st.st_mtime_ns, st.st_size, rec)
    return rec


def _fields(line: str) -> list[str]:
    """A line's fields: a ``#`` comment dropped, commas read as blanks."""
    return line.partition("#")[0].replace(",", " ").split()


def _is_number(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def parse_recording(text: str, name: str = "<recording>", frames_per_s: float = FRAMES_PER_S) -> Recording:
    """Parse the text of a trajectory file; ``name`` is used in error messages."""
    split = [_fields(ln) for ln in text.splitlines()]
    head = next((i for i, s in enumerate(split) if s), None)
    if head is not None and not any(_is_number(tok) for tok in split[head]):
        split[head] = []  # a header line ("frame,ped,x,y")
    counts = np.fromiter((len(s) for s in split), dtype=np.int64, count=len(split))
    bad = np.flatnonzero((counts != 0) & (counts != 4))
    if bad.size:
        n = int(bad[0])
        raise ConfigError(
            f"{name}, line {n + 1}: expected 4 fields 'frame pedestrian_id x_m y_m', got {counts[n]}"
        )
    rows = np.flatnonzero(counts == 4)
    if rows.size == 0:
        raise ConfigError(f"{name}: replay file holds no trajectory rows")
    try:
        values = np.array([tok for i in rows for tok in split[i]], dtype=np.float64).reshape(-1, 4)
    except ValueError:
        for row in rows:
            for tok in split[row]:
                if not _is_number(tok):
                    raise ConfigError(
                        f"{name}, line {row + 1}: '{tok[:40]}' is not a number "
                        "(want 'frame pedestrian_id x_m y_m')"
                    ) from None
        raise ConfigError(f"{name}: unparsable numbers") from None  # pragma: no cover - numpy/float disagree
    finite = np.isfinite(values).all(axis=1)
    if not finite.all():
        n = int(rows[np.flatnonzero(~finite)[0]])
        raise ConfigError(f"{name}, line {n + 1}: non-finite value (NaN or inf)")
    frame, pid = values[:, 0], values[:, 1]
    order = np.lexsort((np.arange(pid.size), pid))  # by pedestrian, file order within
    same = pid[order][1:] == pid[order][:-1]
    step = frame[order][1:] - frame[order][:-1]
    wrong = np.flatnonzero(same & (step <= 0))
    if wrong.size:
        later, earlier = order[wrong + 1], order[wrong]
        k = int(np.argmin(later))  # report the first offending line of the file
        i, j = int(later[k]), int(earlier[k])
        what = "repeats frame" if frame[i] == frame[j] else "goes back to frame"
        raise ConfigError(
            f"{name}, line {rows[i] + 1}: pedestrian {_fmt(pid[i])} {what} {_fmt(frame[i])} "
            f"(after frame {_fmt(frame[j])} on line {rows[j] + 1}); frames must increase per pedestrian"
        )
    values = values[order]
    ids, first = np.unique(values[:, 1], return_index=True)
    offsets = np.append(first, values.shape[0]).astype(np.int64)
    return Recording(
        path=name,
        ids=_frozen(ids, np.float64),
        offsets=_frozen(offsets, np.int64),
        t=_frozen(values[:, 0] / frames_per_s, np.float64),
        xy=_frozen(values[:, 2:4], np.float64),
    )


def _fmt(v: float) -> str:
    return str(int(v)) if float(v).is_integer() else repr(float(v))


WALKING_PACE_MPS = (0.25, 4.0)  # a recording's mean speed outside this is unlikely to be people walking
_PACE_WARNED: set[tuple[str, float]] = set()


def check_walking_pace(recording: Recording, frames_per_s: float = FRAMES_PER_S) -> str | None:
    """A one-line warning (printed to stderr once per file and rate, and returned) when the recorded people
    move at a mean speed no pedestrian walks at, the sign of a wrong ``frames_per_s`` or of positions that
    are not in metres; None when the pace is plausible. Not an error: a scene of runners or of a slow
    queue may be meant."""
    speed = scene_summary(recording).mean_speed_mps
    lo, hi = WALKING_PACE_MPS
    if lo <= speed <= hi or speed == 0.0 or not math.isfinite(speed):  # 0: nobody has two rows
        return None
    message = (
        f"risknav: warning: {recording.path}: the recorded people move at {speed:.2f} m/s on average "
        f"with frames_per_s = {_fmt(frames_per_s)} (walking is about 0.7-1.5 m/s); check the recording's "
        "frame rate (frames_per_s) and that its positions are in metres"
    )
    key = (recording.path, frames_per_s)
    if key not in _PACE_WARNED:
        _PACE_WARNED.add(key)
        sys.stderr.write(message + "\n")
    return message


# ------------------------------------------------------------------------------------------- summary
@dataclass(frozen=True)
class SceneSummary:
    """What a recording holds, for choosing its scaling (recorded units)."""

    file: str
    t_start_s: float
    t_end_s: float
    duration_s: float
    bbox: tuple[float, float, float, float]
    center: tuple[float, float]
    pedestrians: int
    mean_speed_mps: float  # total path length / total time alive
    peak_simultaneous: int  # most pedestrians alive at one recorded instant
    mean_simultaneous: float  # pedestrians alive, averaged over the recorded instants

    def __str__(self) -> str:
        x0, y0, x1, y1 = self.bbox
        return (
            f"{Path(self.file).name}: {self.duration_s:.1f} s ({self.t_start_s:.1f}-{self.t_end_s:.1f}), "
            f"bbox x [{x0:.2f}, {x1:.2f}] y [{y0:.2f}, {y1:.2f}] m, centre ({self.center[0]:.2f}, "
            f"{self.center[1]:.2f}), {self.pedestrians} pedestrians, "
            f"mean speed {self.mean_speed_mps:.2f} m/s, "
            f"alive at once: mean {self.mean_simultaneous:.1f}, peak {self.peak_simultaneous}"
        )


def scene_summary(recording: Recording) -> SceneSummary:
    """Duration, bounding box, pedestrian count, mean walking speed and crowding of a recording."""
    r = recording
    last_rows = r.offsets[1:] - 1
    d = np.diff(r.xy, axis=0)
    length = np.hypot(d[:, 0], d[:, 1])
    dt = np.diff(r.t)
    within = np.ones(r.t.size - 1, dtype=bool)
    within[last_rows[:-1]] = False  # the step from one pedestrian's last row to the next one's first
    total_time = float(dt[within].sum())
    speed = float(length[within].sum() / total_time) if total_time > 0 else 0.0
    instants = np.unique(r.t)
    alive = np.searchsorted(np.sort(r.t_first), instants, side="right") - np.searchsorted(
        np.sort(r.t_last), instants, side="left"
    )
    return SceneSummary(
        file=r.path,
        t_start_s=r.t_start_s,
        t_end_s=r.t_end_s,
        duration_s=r.t_end_s - r.t_start_s,
        bbox=r.bbox,
        center=r.bbox_center,
        pedestrians=r.n_pedestrians,
        mean_speed_mps=speed,
        peak_simultaneous=int(alive.max()),
        mean_simultaneous=float(alive.mean()),
    )


# -------------------------------------------------------------------------------------------- kernels
@numba.njit(cache=True)
def _locate(ta: FloatArray, a: int, b: int, t: float) -> int:
    """Segment ``k`` in ``[a, b - 2]`` with ``ta[k] <= t < ta[k + 1]`` (the first/last one outside)."""
    if t <= ta[a]:
        return a
    if t >= ta[b - 1]:
        return b - 2
    lo, hi = a, b - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if ta[mid] <= t:
            lo = mid
        else:
            hi = mid
    return lo


@numba.njit(cache=True)
def _at(ta: FloatArray, xy: FloatArray, k: int, t: float) -> tuple[float, float]:
    """Position at ``t`` on the line through samples ``k`` and ``k + 1`` (exact at both samples)."""
    u = (t - ta[k]) / (ta[k + 1] - ta[k])
    return (1.0 - u) * xy[k, 0] + u * xy[k + 1, 0], (1.0 - u) * xy[k, 1] + u * xy[k + 1, 1]


@numba.njit(cache=True)
def _visits(
    ta: FloatArray,
    xy: FloatArray,
    offsets: IntArray,
    rows: IntArray,
    dt: float,
    n_steps: int,
    hw: float,
    hh: float,
) -> tuple[IntArray, IntArray, IntArray]:
    """Runs of control steps ``k`` (``0 <= k <= n_steps``, time ``k dt``) during which pedestrian
    ``rows[r]`` is alive with its disc inside the arena: ``(first k, last k, r)`` per run."""
    lo = np.empty(rows.size, dtype=np.int64)
    hi = np.empty(rows.size, dtype=np.int64)
    cap = 0
    for r in range(rows.size):
        a, b = offsets[rows[r]], offsets[rows[r] + 1]
        lo[r] = max(0, int(math.floor(ta[a] / dt)) - 1)
        hi[r] = min(n_steps, int(math.ceil(ta[b - 1] / dt)) + 1)
        cap += max(0, hi[r] - lo[r] + 2) // 2 + 1
    k_first = np.empty(cap, dtype=np.int64)
    k_last = np.empty(cap, dtype=np.int64)
    who = np.empty(cap, dtype=np.int64)
    m = 0
    for r in range(rows.size):
        a, b = offsets[rows[r]], offsets[rows[r] + 1]
        was = False
        seg = a  # times grow with k: walk the segments instead of searching
        for k in range(lo[r], hi[r] + 1):
            t = k * dt
            now = False
            if ta[a] <= t <= ta[b - 1]:
                while seg < b - 2 and ta[seg + 1] <= t:
                    seg += 1
                x, y = _at(ta, xy, seg, t)
                now = abs(x) <= hw and abs(y) <= hh
            if now and not was:
                k_first[m] = k
                who[m] = r
            elif was and not now:
                k_last[m] = k - 1
                m += 1
            was = now
        if was:
            k_last[m] = hi[r]
            m += 1
    return k_first[:m], k_last[:m], who[:m]


@numba.njit(cache=True)
def _near_at_start(
    ta: FloatArray, xy: FloatArray, offsets: IntArray, points: FloatArray, dist: float
) -> NDArray[np.bool_]:
    """Whether each pedestrian, alive at ``t = 0``, has its centre nearer than ``dist`` to a point."""
    n = offsets.size - 1
    out = np.zeros(n, dtype=np.bool_)
    for r in range(n):
        a, b = offsets[r], offsets[r + 1]
        if ta[a] <= 0.0 <= ta[b - 1]:
            x, y = _at(ta, xy, _locate(ta, a, b, 0.0), 0.0)
            for j in range(points.shape[0]):
                if math.hypot(x - points[j, 0], y - points[j, 1]) < dist:
                    out[r] = True
    return out


@numba.njit(cache=True)
def _step_kernel(
    ta: FloatArray,
    xy: FloatArray,
    offsets: IntArray,
    slot_offsets: IntArray,
    v_first: IntArray,
    v_last: IntArray,
    v_ped: IntArray,
    indices: IntArray,
    park: FloatArray,
    schedule_dt: float,
    t: float,
    dt: float,
    reset: bool,
    current: IntArray,
    positions: FloatArray,
    out_velocity: FloatArray,
    active: NDArray[np.bool_],
) -> None:
    """One control period for every slot. ``reset``: place everyone present at ``t`` and write the
    interpolation's velocity; else write the desired velocity that lands on the recording at ``t + dt``,
    its catch-up (beyond the recorded velocity) at most ``CATCH_UP_FRACTION`` of the recorded speed plus
    ``CATCH_UP_MPS``."""
    k = int(math.floor(t / schedule_dt + 0.5))
    t1 = t + dt
    for s in range(indices.size):
        i = indices[s]
        # the slot's visit with v_first <= k (visits of a slot are disjoint and in time order)
        lo, hi = slot_offsets[s], slot_offsets[s + 1]
        j = -1
        if hi > lo and v_first[lo] <= k:
            while hi - lo > 1:
                mid = (lo + hi) // 2
                if v_first[mid] <= k:
                    lo = mid
                else:
                    hi = mid
            if k <= v_last[lo]:
                j = lo
        if j >= 0:
            p = v_ped[j]
            a, b = offsets[p], offsets[p + 1]
            kk = _locate(ta, a, b, t)
            x0, y0 = _at(ta, xy, kk, t)  # where the recording has it now
            if reset or current[s] != j:  # enters: appears at its recorded point
                positions[i, 0], positions[i, 1] = x0, y0
                if reset:
                    h = ta[kk + 1] - ta[kk]
                    out_velocity[i, 0] = (xy[kk + 1, 0] - xy[kk, 0]) / h
                    out_velocity[i, 1] = (xy[kk + 1, 1] - xy[kk, 1]) / h
            if not reset:
                # where the recording puts it at the period's end (past its last frame: the last segment
                # on); t1's segment is t's or a later one, as _locate would find it
                k1 = kk
                while k1 < b - 2 and ta[k1 + 1] <= t1:
                    k1 += 1
                x1, y1 = _at(ta, xy, k1, t1)
                out_velocity[i, 0] = (x1 - positions[i, 0]) / dt
                out_velocity[i, 1] = (y1 - positions[i, 1]) / dt
                # held back (a wall of the room that the recording walked through): walk on at the
                # recorded pace and make up the lag at most CATCH_UP_* faster, not in one leap
                vx, vy = (x1 - x0) / dt, (y1 - y0) / dt
                cx, cy = out_velocity[i, 0] - vx, out_velocity[i, 1] - vy
                c = math.hypot(cx, cy)
                cap = CATCH_UP_FRACTION * math.hypot(vx, vy) + CATCH_UP_MPS
                if c > cap:
                    out_velocity[i, 0] = vx + cx * (cap / c)
                    out_velocity[i, 1] = vy + cy * (cap / c)
            active[i] = True
        else:
            positions[i, 0], positions[i, 1] = park[s, 0], park[s, 1]
            out_velocity[i, 0] = out_velocity[i, 1] = 0.0
            active[i] = False
        current[s] = j


# ------------------------------------------------------------------------------------------- the model
class ReplayCrowd(CrowdModel):
    """Recorded pedestrians replayed over one episode; build it with :func:`replay_episode`.

    Tracks (arena time ``t`` s, arena position ``xy`` m): pedestrian ``p`` of the pool owns rows
    ``offsets[p]:offsets[p + 1]`` (at least two) and was recorded as ``pedestrian_ids[p]``. The schedule
    says who occupies which obstacle slot when: slot ``s`` hosts visits ``slot_offsets[s] ...
    slot_offsets[s + 1] - 1``, visit ``v`` being pedestrian ``visit_ped[v]`` present from control step
    ``visit_first[v]`` to ``visit_last[v]`` (time ``k * dt_s``), in time order. Everything but the slots'
    current visits is read-only and shared between copies.
    """

    name = "replay"

    def __init__(
        self,
        indices: IntArray,
        *,
        t: FloatArray,
        xy: FloatArray,
        offsets: IntArray,
        pedestrian_ids: FloatArray,
        slot_offsets: IntArray,
        visit_first: IntArray,
        visit_last: IntArray,
        visit_ped: IntArray,
        dt_s: float,
        radius_m: float,
    ) -> None:
        super().__init__(indices)
        n = self.indices.size
        self.indices = _frozen(self.indices, np.int64)
        self.t = _frozen(t, np.float64)
        self.xy = _frozen(np.asarray(xy, dtype=np.float64).reshape(-1, 2), np.float64)
        self.offsets = _frozen(offsets, np.int64)
        self.pedestrian_ids = _frozen(pedestrian_ids, np.float64)
        self.slot_offsets = _frozen(slot_offsets, np.int64)
        self.visit_first = _frozen(visit_first, np.int64)
        self.visit_last = _frozen(visit_last, np.int64)
        self.visit_ped = _frozen(visit_ped, np.int64)
        n_ped = self.pedestrian_ids.size
        if self.offsets.shape != (n_ped + 1,) or (n_ped and np.diff(self.offsets).min() < 2):
            raise ValueError("offsets must give every pedestrian at least two samples")
        if self.slot_offsets.shape != (n + 1,) or self.slot_offsets[-1] != self.visit_ped.size:
            raise ValueError("slot_offsets must split the visits among the slots")
        self.dt_s = float(dt_s)
        self.radius_m = float(radius_m)
        self.radii = _frozen(np.full(n, self.radius_m), np.float64)
        park = np.column_stack(
            [PARK_ORIGIN_M + PARK_SPACING_M * self.indices.astype(np.float64), np.full(n, PARK_ORIGIN_M)]
        )
        self.park = _frozen(park, np.float64)
        self.current = np.full(n, -1, dtype=np.int64)  # each slot's visit now, -1 parked

    def __deepcopy__(self, memo: dict[int, Any]) -> ReplayCrowd:
        new = copy.copy(self)  # tracks and schedule are read-only: shared
        new.current = self.current.copy()
        memo[id(self)] = new
        return new

    @property
    def n_pedestrians(self) -> int:
        """Recorded pedestrians that appear in this episode (several may share a slot in turn)."""
        return int(self.pedestrian_ids.size)

    def _run(self, state: CrowdState, out: FloatArray, reset: bool) -> None:
        if self.indices.size == 0:
            return
        if abs(state.dt_s - self.dt_s) > 1e-9 * self.dt_s:
            raise ValueError(f"replay crowd scheduled for dt {self.dt_s} s, stepped with {state.dt_s} s")
        _step_kernel(
            self.t,
            self.xy,
            self.offsets,
            self.slot_offsets,
            self.visit_first,
            self.visit_last,
            self.visit_ped,
            self.indices,
            self.park,
            self.dt_s,
            float(state.time_s),
            float(state.dt_s),
            reset,
            self.current,
            state.positions,
            out,
            state.active,
        )

    def reset(self, state: CrowdState, rng: np.random.Generator, velocities: FloatArray) -> None:
        self._run(state, velocities, True)

    def update(self, state: CrowdState, rng: np.random.Generator, desired: FloatArray) -> None:
        self._run(state, desired, False)

    def slot_pedestrian_ids(self) -> FloatArray:
        """The recorded id of the pedestrian each slot shows now (NaN where the slot is parked)."""
        ped = np.where(self.current >= 0, self.visit_ped[np.maximum(self.current, 0)], -1)
        return np.where(ped >= 0, self.pedestrian_ids[np.maximum(ped, 0)], np.nan)


def episode_start_s(rng: np.random.Generator, start_s: float, start_jitter_s: float) -> float:
    """The recording time at an episode's start: ``start_s + U(0, start_jitter_s)`` (always one draw)."""
    return float(start_s + rng.uniform(0.0, 1.0) * start_jitter_s)


def _assign_slots(k_first: IntArray, k_last: IntArray, order: IntArray, gap: int) -> tuple[IntArray, int]:
    """Greedy interval partitioning: each visit (in ``order``) takes the lowest-numbered slot that has
    been free for at least ``gap`` control steps; returns each visit's slot and the number of slots."""
    slot = np.empty(k_first.size, dtype=np.int64)
    free: list[int] = []  # heap of free slot numbers
    busy: list[tuple[int, int]] = []  # heap of (last busy step, slot)
    n = 0
    for v in order:
        while busy and busy[0][0] + gap < k_first[v]:
            heapq.heappush(free, heapq.heappop(busy)[1])
        if free:
            s = heapq.heappop(free)
        else:
            s, n = n, n + 1
        slot[v] = s
        heapq.heappush(busy, (int(k_last[v]), s))
    return slot, n


def replay_episode(
    recording: Recording,
    *,
    start_s: float,
    time_scale: float = 1.0,
    space_scale: float = 1.0,
    center: Sequence[float] | None = None,
    radius_m: float,
    duration_s: float,
    dt_s: float,
    arena_width_m: float,
    arena_height_m: float,
    exclude_points: Sequence[Sequence[float]] | FloatArray = (),
    exclude_radius_m: float = EXCLUDE_RADIUS_M,
    first_index: int = 0,
    reuse_slots: bool = True,
) -> ReplayCrowd:
    """The replay crowd of one episode, driving obstacles ``first_index ... first_index + slots - 1``.

    Arena time ``t`` shows recording time ``start_s + t * time_scale``; a recorded point ``p`` sits at
    ``(p - center) * space_scale`` (``center`` defaults to the recording's bounding-box centre; the arena
    is centred on the origin). A pedestrian is *present* at control step ``k`` (time ``k * dt_s``,
    ``0 <= k <= ceil(duration_s / dt_s)``) when it is alive (between its first and last frame) and its
    disc is inside the arena (``|x| <= w/2 - r``, ``|y| <= h/2 - r``). Left out of the episode: those
    alive at ``t = 0`` whose disc reaches within ``exclude_radius_m`` of an exclude point (centre distance
    ``< exclude_radius_m + radius_m``; pass the robot's start and the goal).

    The schedule covers ``duration_s`` (pass the episode's time limit plus any look-ahead a planner
    steps a copy for): after it every slot is parked.

    ``reuse_slots``: a slot parked for at least one control step is given to the next pedestrian that
    enters, so the number of slots is about the most pedestrians present at once (not everyone who
    appears during the episode); ``False`` gives every pedestrian its own slot (ordered by recorded id).
    """
    where = f"replay of {recording.path}"
    for key, value in (
        ("time_scale", time_scale),
        ("space_scale", space_scale),
        ("radius_m", radius_m),
        ("duration_s", duration_s),
        ("dt_s", dt_s),
    ):
        if not (math.isfinite(value) and value > 0):
            raise ConfigError(f"{where}: {key} must be a finite number > 0, got {value!r}")
    if not (math.isfinite(start_s) and exclude_radius_m >= 0):
        raise ConfigError(f"{where}: start_s must be finite and exclude_radius_m >= 0")
    if min(arena_width_m, arena_height_m) <= 2 * radius_m:
        raise ConfigError(f"{where}: radius_m {radius_m} does not fit the arena")
    c = np.array(recording.bbox_center if center is None else (center[0], center[1]), dtype=np.float64)
    r = recording
    n_steps = int(math.ceil(duration_s / dt_s - 1e-9))
    # candidates: alive around the episode's window (recording time), with two samples at least
    w0, w1 = start_s - dt_s * time_scale, start_s + (n_steps + 1) * dt_s * time_scale
    rows = np.flatnonzero((r.t_first <= w1) & (r.t_last >= w0) & (np.diff(r.offsets) >= 2))
    take, offsets = _gather(r.offsets, rows)
    ta = (r.t[take] - start_s) / time_scale  # arena time and position of the candidates' samples
    xy = (r.xy[take] - c) * space_scale
    points = np.ascontiguousarray(np.asarray(exclude_points, dtype=np.float64).reshape(-1, 2))
    keep = ~_near_at_start(ta, xy, offsets, points, exclude_radius_m + radius_m)
    hw, hh = 0.5 * arena_width_m - radius_m, 0.5 * arena_height_m - radius_m
    k_first, k_last, who = _visits(ta, xy, offsets, np.flatnonzero(keep), dt_s, n_steps, hw, hh)
    who = np.flatnonzero(keep)[who]
    # the pool: candidates with at least one visit, ordered by recorded id (rows are)
    used, who = np.unique(who, return_inverse=True)
    if reuse_slots:
        order = np.lexsort((who, k_first))  # by entry step, then recorded id
        slot, n_slots = _assign_slots(k_first, k_last, order, gap=1)
    else:
        slot, n_slots = who.astype(np.int64), used.size
    by_slot = np.lexsort((k_first, slot))
    slot_offsets = np.searchsorted(slot[by_slot], np.arange(n_slots + 1)).astype(np.int64)
    take, offsets = _gather(offsets, used)
    return ReplayCrowd(
        first_index + np.arange(n_slots, dtype=np.int64),
        t=ta[take],
        xy=xy[take],
        offsets=offsets,
        pedestrian_ids=r.ids[rows[used]],
        slot_offsets=slot_offsets,
        visit_first=k_first[by_slot],
        visit_last=k_last[by_slot],
        visit_ped=who[by_slot].astype(np.int64),
        dt_s=dt_s,
        radius_m=radius_m,
    )


def _gather(offsets: IntArray, rows: IntArray) -> tuple[IntArray, IntArray]:
    """Sample indices of pedestrians ``rows`` (in order) and their offsets in the gathered arrays."""
    lengths = offsets[rows + 1] - offsets[rows]
    new = np.zeros(rows.size + 1, dtype=np.int64)
    np.cumsum(lengths, out=new[1:])
    take = np.repeat(offsets[rows] - new[:-1], lengths) + np.arange(int(new[-1]))
    return take.astype(np.int64), new


def free_run(crowd: ReplayCrowd, duration_s: float) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """Replay ``crowd`` alone (no walls, nobody in the way) for ``duration_s``: positions ``(K, n, 2)``,
    desired velocities ``(K, n, 2)`` and presence ``(K, n)`` at each control time ``k dt``, slots
    renumbered from 0. For tools and tests: choosing a scene's scaling, window and density."""
    n = crowd.indices.size
    probe = copy.deepcopy(crowd)
    probe.indices = _frozen(np.arange(n), np.int64)
    state = CrowdState(
        time_s=0.0,
        dt_s=crowd.dt_s,
        positions=np.zeros((n, 2)),
        velocities=np.zeros((n, 2)),
        radii=crowd.radii.copy(),
        active=np.zeros(n, dtype=bool),
        walls=np.zeros((0, 4)),
        robot_position=np.zeros(2),
        robot_velocity=np.zeros(2),
        robot_radius_m=0.0,
    )
    rng = np.random.default_rng(0)  # unused: a replay draws nothing
    probe.reset(state, rng, state.velocities)
    steps = int(math.ceil(duration_s / crowd.dt_s - 1e-9))
    pos = np.zeros((steps, n, 2))
    vel = np.zeros((steps, n, 2))
    act = np.zeros((steps, n), dtype=bool)
    desired = np.zeros((n, 2))
    for k in range(steps):
        state.time_s = k * crowd.dt_s
        probe.update(state, rng, desired)
        pos[k], vel[k], act[k] = state.positions, desired, state.active
        state.positions += desired * crowd.dt_s
    return pos, vel, act
