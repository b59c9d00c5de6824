"""The ``replay`` crowd: recorded pedestrians replayed as a scene (SPEC 3.6), with known answers."""

from __future__ import annotations

import copy
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import risknav.sim
from risknav.config import ConfigError
from risknav.sim.crowd import CompositeCrowd
from risknav.sim.crowd.base import CrowdState
from risknav.sim.crowd.replay import (
    CATCH_UP_FRACTION,
    CATCH_UP_MPS,
    PARK_ORIGIN_M,
    PARK_SPACING_M,
    Recording,
    ReplayCrowd,
    episode_start_s,
    free_run,
    load_recording,
    parse_recording,
    replay_episode,
    scene_summary,
)

DATA = Path(risknav.sim.__file__).parent / "scenario_files" / "ethucy"
FILES = {  # README: rows, pedestrians
    "biwi_hotel.txt": (6543, 389),
    "crowds_zara01.txt": (5153, 148),
    "crowds_zara02.txt": (9722, 204),
    "students003.txt": (17953, 434),
    "uni_examples.txt": (2747, 118),
}
DT = 0.1


def write(tmp_path: Path, rows: Sequence[tuple[float, float, float, float]], name: str = "rec.txt") -> Path:
    p = tmp_path / name
    p.write_text("".join(f"{f}\t{i}\t{x}\t{y}\n" for f, i, x, y in rows))
    return p


def episode(rec: Recording, **kw: Any) -> ReplayCrowd:
    args: dict[str, Any] = dict(
        start_s=0.0,
        time_scale=1.0,
        space_scale=1.0,
        center=(0.0, 0.0),
        radius_m=0.1,
        duration_s=10.0,
        dt_s=DT,
        arena_width_m=4.0,
        arena_height_m=4.0,
    )
    args.update(kw)
    return replay_episode(rec, **args)


def make_state(n: int, dt: float = DT) -> CrowdState:
    return CrowdState(
        time_s=0.0,
        dt_s=dt,
        positions=np.zeros((n, 2)),
        velocities=np.zeros((n, 2)),
        radii=np.full(n, 0.1),
        active=np.ones(n, dtype=bool),
        walls=np.zeros((0, 4)),
        robot_position=np.zeros(2),
        robot_velocity=np.zeros(2),
        robot_radius_m=0.105,
    )


class Loop:
    """The tiny world of these tests: positions += desired * dt, time = k * dt."""

    def __init__(self, crowd: ReplayCrowd, n: int | None = None) -> None:
        self.crowd = crowd
        self.n = crowd.indices.size if n is None else n
        self.state = make_state(self.n, crowd.dt_s)
        self.rng = np.random.default_rng(0)
        self.desired = np.zeros((self.n, 2))
        self.k = 0
        crowd.reset(self.state, self.rng, self.state.velocities)

    def update(self) -> None:
        self.state.time_s = self.k * self.crowd.dt_s
        self.crowd.update(self.state, self.rng, self.desired)

    def integrate(self) -> None:
        self.state.positions += self.desired * self.crowd.dt_s
        self.k += 1

    def step(self) -> None:
        self.update()
        self.integrate()


def raw_track(path: Path, pid: float) -> tuple[np.ndarray, np.ndarray]:
    a = np.loadtxt(path)
    a = a[a[:, 1] == pid]
    return a[:, 0] / 25.0, a[:, 2:4]


# -------------------------------------------------------------------------------------------- loading
def test_load_parses_sorts_and_times(tmp_path: Path) -> None:
    p = write(
        tmp_path, [(0, 2, 5.0, 6.0), (0, 1, 1.0, 2.0), (10, 1, 1.5, 2.5), (10, 2, 5.5, 6.5), (20, 1, 2, 3)]
    )
    r = load_recording(p)
    assert r.path == str(p)
    np.testing.assert_array_equal(r.ids, [1, 2])
    np.testing.assert_array_equal(r.offsets, [0, 3, 5])
    np.testing.assert_allclose(r.t, [0.0, 0.4, 0.8, 0.0, 0.4])  # frame / 25 s, 10 frames = 0.4 s
    np.testing.assert_allclose(r.xy, np.array([[1, 2], [1.5, 2.5], [2, 3], [5, 6], [5.5, 6.5]]))
    assert r.bbox == (1.0, 2.0, 5.5, 6.5)
    assert not r.t.flags.writeable and not r.xy.flags.writeable


def test_load_is_cached_per_path_and_mtime(tmp_path: Path) -> None:
    p = write(tmp_path, [(0, 1, 0, 0), (10, 1, 1, 0)])
    a = load_recording(p)
    assert load_recording(str(p)) is a
    assert load_recording(tmp_path / "." / "rec.txt") is a  # same resolved path
    write(tmp_path, [(0, 1, 0, 0), (10, 1, 2, 0), (20, 1, 3, 0)])
    st = p.stat()
    os.utime(p, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))
    b = load_recording(p)
    assert b is not a and b.xy.shape == (3, 2)


def test_blank_lines_and_spaces_are_accepted(tmp_path: Path) -> None:
    p = tmp_path / "r.txt"
    p.write_text("\n0 1 0.0 0.0\n\n10  1  1.0 0.0\n\n")
    assert load_recording(p).t.size == 2
    p.write_bytes("\ufeff0\t1\t0\t0\r\n10\t1\t1\t0\r\n".encode())  # byte-order mark, CRLF
    assert load_recording(p).t.size == 2


def test_comma_separated_files_with_a_header_and_comments(tmp_path: Path) -> None:
    """A CSV export reads the same as the tab-separated file: commas are blanks, ``#`` starts a comment
    and a first line without a number is a header."""
    tab = tmp_path / "tab.txt"
    tab.write_text("0\t1\t0.0\t0.5\n10\t1\t1.0\t0.5\n10\t2\t3.0\t3.0\n")
    csv = tmp_path / "rec.csv"
    csv.write_text("frame,ped,x,y\n# exported\n0,1,0.0,0.5\n10, 1, 1.0, 0.5  # a comment\n10,2,3.0,3.0\n")
    a, b = load_recording(tab), load_recording(csv)
    for field in ("ids", "offsets", "t", "xy"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    # only the first line may be a header: a word later on is still an error naming its line
    bad = tmp_path / "bad.csv"
    bad.write_text("frame,ped,x,y\n0,1,0,0\nframe,ped,x,y\n")
    with pytest.raises(ConfigError, match=r"line 3: 'frame' is not a number"):
        load_recording(bad)


def test_frames_per_s_sets_the_recording_clock(tmp_path: Path) -> None:
    p = write(tmp_path, [(0, 1, 0.0, 0.0), (6, 1, 0.6, 0.0), (12, 1, 1.2, 0.0)])
    np.testing.assert_allclose(load_recording(p).t, [0.0, 0.24, 0.48])  # the ETH/UCY default, 25 per s
    fifteen = load_recording(p, frames_per_s=15.0)  # biwi_eth.txt's rate: 6 frames per 0.4 s
    np.testing.assert_allclose(fifteen.t, [0.0, 0.4, 0.8])
    assert load_recording(p, frames_per_s=15.0) is fifteen and load_recording(p) is not fifteen
    for bad in (0.0, -2.0, float("nan"), float("inf")):
        with pytest.raises(ConfigError, match="frames_per_s must be a positive number"):
            load_recording(p, frames_per_s=bad)


BAD = {
    "three_fields": ("0\t1\t0\t0\n10\t1\t1\n", "line 2"),
    "five_fields": ("0\t1\t0\t0\t9\n", "line 1"),
    "not_a_number": ("0\t1\t0\t0\n10\t1\tabc\t0\n", "line 2"),
    "nan": ("0\t1\t0\t0\n10\t1\tnan\t0\n", "line 2"),
    "inf": ("0\t1\t0\t0\n\n10\t1\t0\t-inf\n", "line 3"),
    "empty": ("", None),
    "blank_only": ("\n  \n", None),
    "duplicate_frame": ("0\t1\t0\t0\n0\t2\t1\t1\n10\t1\t1\t0\n10\t1\t2\t0\n", "line 4"),
    "backwards": ("0\t1\t0\t0\n20\t1\t1\t0\n10\t1\t2\t0\n", "line 3"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_files_raise_one_line_config_error(tmp_path: Path, case: str) -> None:
    text, line = BAD[case]
    p = tmp_path / f"{case}.txt"
    p.write_text(text)
    with pytest.raises(ConfigError) as err:
        load_recording(p)
    msg = str(err.value)
    assert str(p) in msg and "\n" not in msg
    if line is not None:
        assert f"{line}:" in msg


def test_missing_unreadable_and_non_utf8_files(tmp_path: Path) -> None:
    for p, what in (
        (tmp_path / "nope.txt", "not found"),
        (tmp_path, "cannot read"),  # a folder
    ):
        with pytest.raises(ConfigError, match=what) as err:
            load_recording(p)
        assert str(p) in str(err.value)
    p = tmp_path / "latin1.txt"
    p.write_bytes(b"0\t1\t0\t0\n10\t1\t\xe9\t0\n")
    with pytest.raises(ConfigError, match="UTF-8") as err:
        load_recording(p)
    assert str(p) in str(err.value) and "\n" not in str(err.value)


def test_error_messages_name_the_pedestrian() -> None:
    with pytest.raises(ConfigError, match=r"pedestrian 7 repeats frame 10"):
        parse_recording("10 7 0 0\n10 7 1 1\n", "x.txt")
    with pytest.raises(ConfigError, match=r"x.txt, line 2: pedestrian 7 goes back to frame 0"):
        parse_recording("10 7 0 0\n0 7 1 1\n", "x.txt")


@pytest.mark.parametrize("name", sorted(FILES))
def test_the_packaged_recordings_load(name: str) -> None:
    r = load_recording(DATA / name)
    rows, peds = FILES[name]
    assert r.t.size == rows and r.n_pedestrians == peds
    assert np.all(np.diff(r.t)[np.diff(np.repeat(np.arange(peds), np.diff(r.offsets))) == 0] > 0)
    s = scene_summary(r)
    assert 0.5 < s.mean_speed_mps < 1.6  # people walk
    assert s.peak_simultaneous >= 9 and s.duration_s > 200
    assert (DATA / "LICENSE.Trajectron-plus-plus").is_file() and (DATA / "README.md").is_file()


def test_scene_summary_known_answer(tmp_path: Path) -> None:
    # ped 1 walks 3-4-5 (5 m) in 1 s (frames 0..25); ped 2 stands 0.4 s, overlapping ped 1 at frame 20
    rows = [(0, 1, 0, 0), (25, 1, 3, 4), (20, 2, 9, 9), (30, 2, 9, 9)]
    s = scene_summary(load_recording(write(tmp_path, rows)))
    assert s.duration_s == pytest.approx(1.2) and s.pedestrians == 2
    assert s.bbox == (0.0, 0.0, 9.0, 9.0) and s.center == (4.5, 4.5)
    assert s.mean_speed_mps == pytest.approx(5.0 / 1.4)  # 5 m over 1.0 s + 0 m over 0.4 s
    assert s.peak_simultaneous == 2
    assert "rec.txt" in str(s)


# ------------------------------------------------------------------------------------- known answers
def test_exact_at_frames_and_interpolated_between(tmp_path: Path) -> None:
    rows = [(0, 1, 0.0, 0.0), (10, 1, 0.4, 0.2), (20, 1, 0.4, 1.0), (30, 1, -0.2, 1.0)]
    rec = load_recording(write(tmp_path, rows))
    crowd = episode(rec)
    assert crowd.indices.size == 1
    loop = Loop(crowd)
    np.testing.assert_allclose(loop.state.positions[0], [0, 0])
    np.testing.assert_allclose(loop.state.velocities[0], [1.0, 0.5])  # the interpolation's slope
    t_rec, xy = raw_track(write(tmp_path, rows, "copy.txt"), 1)
    for k in range(1, 12):
        loop.step()
        t = k * DT
        want = [np.interp(t, t_rec, xy[:, 0]), np.interp(t, t_rec, xy[:, 1])]
        np.testing.assert_allclose(loop.state.positions[0], want, atol=1e-12)
        if k in (4, 8):  # recorded frames 10 and 20
            np.testing.assert_allclose(loop.state.positions[0], xy[k // 4], atol=1e-12)
        if k == 2:  # half-way between frames 0 and 10
            np.testing.assert_allclose(loop.state.positions[0], [0.2, 0.1], atol=1e-12)


def test_space_scale_time_scale_and_center(tmp_path: Path) -> None:
    rows = [(0, 1, 10.0, 20.0), (100, 1, 14.0, 20.0), (200, 1, 14.0, 24.0)]  # frames 0, 4 s, 8 s
    rec = load_recording(write(tmp_path, rows))
    crowd = episode(rec, start_s=2.0, time_scale=2.0, space_scale=0.25, center=(12.0, 22.0), dt_s=0.5)
    loop = Loop(crowd)
    # t = 0 shows recording time 2 s: (12, 20) -> ((12 - 12) * 0.25, (20 - 22) * 0.25)
    np.testing.assert_allclose(loop.state.positions[0], [0.0, -0.5])
    # speed: recorded 1 m/s x space 0.25 x time 2
    np.testing.assert_allclose(loop.state.velocities[0], [0.5, 0.0])
    # arena time k * 0.5 s shows recording time 2 + k s
    want = {1: [0.25, -0.5], 2: [0.5, -0.5], 3: [0.5, -0.25], 4: [0.5, 0.0], 5: [0.5, 0.25], 6: [0.5, 0.5]}
    for k in range(1, 7):
        loop.step()
        np.testing.assert_allclose(loop.state.positions[0], want[k], atol=1e-12)
    loop.update()  # k = 6: recording time 8 s, the last frame
    assert loop.state.active[0]
    loop.integrate()
    loop.update()  # k = 7: recording time 9 s, gone
    assert not loop.state.active[0]


def test_default_center_is_the_bounding_box_centre(tmp_path: Path) -> None:
    rec = load_recording(write(tmp_path, [(0, 1, 2.0, 4.0), (10, 1, 6.0, 8.0)]))
    crowd = episode(rec, center=None, space_scale=0.5)
    loop = Loop(crowd)
    np.testing.assert_allclose(loop.state.positions[0], [-1.0, -1.0])  # ((2, 4) - (4, 6)) * 0.5


def test_real_scene_matches_the_file_everywhere() -> None:
    path = DATA / "students003.txt"
    rec = load_recording(path)
    kw = dict(start_s=40.0, time_scale=0.5, space_scale=0.6, center=(7.9, 7.6), radius_m=0.15, dt_s=0.15)
    crowd = episode(rec, duration_s=30.0, arena_width_m=4.8, arena_height_m=4.8, **kw)
    raw = np.loadtxt(path)
    tracks = {float(pid): raw[raw[:, 1] == pid] for pid in np.unique(raw[:, 1])}
    loop = Loop(crowd)
    seen = 0
    for _ in range(60):
        loop.update()  # after the update: entering pedestrians placed at their recorded point
        t = loop.k * 0.15
        ids = crowd.slot_pedestrian_ids()
        act = loop.state.active
        np.testing.assert_array_equal(act, ~np.isnan(ids))
        for s in np.flatnonzero(act):
            track = tracks[float(ids[s])]
            tr = 40.0 + 0.5 * t
            want = (
                np.array([np.interp(tr, track[:, 0] / 25, track[:, c]) for c in (2, 3)]) - (7.9, 7.6)
            ) * 0.6
            np.testing.assert_allclose(loop.state.positions[s], want, atol=1e-9)
            assert np.all(np.abs(want) <= 2.4 - 0.15 + 1e-12)
            assert track[0, 0] / 25 <= tr <= track[-1, 0] / 25
            seen += 1
        # and everyone the file has alive with the disc inside is shown
        expect = set()
        for pid, track in tracks.items():
            tr = 40.0 + 0.5 * t
            if track[0, 0] / 25 <= tr <= track[-1, 0] / 25:
                xy = (
                    np.array([np.interp(tr, track[:, 0] / 25, track[:, c]) for c in (2, 3)]) - (7.9, 7.6)
                ) * 0.6
                if np.all(np.abs(xy) <= 2.4 - 0.15):
                    expect.add(pid)
        assert expect == {float(i) for i in ids[act]}
        parked = np.flatnonzero(~act)
        np.testing.assert_array_equal(
            loop.state.positions[parked, 0], PARK_ORIGIN_M + PARK_SPACING_M * parked
        )
        np.testing.assert_array_equal(loop.desired[parked], 0.0)
        loop.integrate()
    assert seen > 300
    assert crowd.indices.size < crowd.n_pedestrians  # slots are reused


def test_presence_only_inside_the_arena(tmp_path: Path) -> None:
    # walks along x from -3.05 to 2.95 m at 1 m/s through a 4 m arena (disc inside: |x| <= 1.9)
    rows = [(25 * i, 1, -3.05 + i, 0.5) for i in range(7)]
    crowd = episode(load_recording(write(tmp_path, rows)), duration_s=6.0)
    loop = Loop(crowd)
    for k in range(60):
        loop.update()
        x = -3.05 + k * DT
        inside = abs(x) <= 1.9
        assert loop.state.active[0] == inside, (k, x)
        if inside:
            assert loop.state.positions[0, 0] == pytest.approx(x, abs=1e-12)
        else:
            np.testing.assert_array_equal(loop.state.positions[0], [PARK_ORIGIN_M, PARK_ORIGIN_M])
            np.testing.assert_array_equal(loop.desired[0], [0.0, 0.0])
        loop.integrate()


def test_an_entering_pedestrian_appears_at_its_recorded_point(tmp_path: Path) -> None:
    # appears at frame 50 (t = 2 s) inside the arena; leaves the recording at frame 100 (t = 4 s)
    rows = [(50, 3, 1.0, -1.0), (75, 3, 0.0, -1.0), (100, 3, 0.0, 0.0)]
    crowd = episode(load_recording(write(tmp_path, rows)), first_index=2)
    loop = Loop(crowd, n=3)
    assert not loop.state.active[2]
    np.testing.assert_array_equal(
        loop.state.positions[2], [PARK_ORIGIN_M + 2 * PARK_SPACING_M, PARK_ORIGIN_M]
    )
    np.testing.assert_array_equal(loop.state.velocities[2], 0.0)
    assert loop.state.active[:2].all()  # other models' obstacles untouched
    for _ in range(20):
        loop.step()
        assert not loop.state.active[2]
    loop.update()  # k = 20: t = 2.0 s, the first frame
    assert loop.state.active[2]
    np.testing.assert_allclose(loop.state.positions[2], [1.0, -1.0], atol=1e-12)
    np.testing.assert_allclose(loop.desired[2], [-1.0, 0.0], atol=1e-12)
    np.testing.assert_array_equal(loop.desired[:2], 0.0)
    loop.integrate()
    for _ in range(20):
        loop.step()
    loop.update()  # k = 41: t = 4.1 s, after its last frame
    assert not loop.state.active[2]


def test_a_small_drift_is_corrected_in_one_period(tmp_path: Path) -> None:
    rows = [(0, 1, -1.0, 0.0), (250, 1, 1.0, 0.0)]  # 0.2 m/s: catch-up up to 0.15 m/s, 0.015 m a period
    loop = Loop(episode(load_recording(write(tmp_path, rows))))
    for _ in range(5):
        loop.step()
    loop.state.positions[0] += (0.006, -0.012)  # a wall slid it
    loop.step()
    np.testing.assert_allclose(loop.state.positions[0], [-1.0 + 6 * 0.02, 0.0], atol=1e-12)


def test_a_pedestrian_held_back_further_walks_on_and_catches_up_slowly(tmp_path: Path) -> None:
    # walking +x at 0.2 m/s; a wall of the room (which the recording walked through) held it 0.6 m back
    rows = [(0, 1, -1.0, 0.0), (250, 1, 1.0, 0.0)]
    loop = Loop(episode(load_recording(write(tmp_path, rows))))
    for _ in range(5):
        loop.step()
    loop.state.positions[0] += (-0.6, 0.0)
    cap = 0.2 + CATCH_UP_FRACTION * 0.2 + CATCH_UP_MPS  # its pace plus the most it makes up
    lags = [0.6]
    for k in range(6, 60):
        loop.update()
        assert 0.2 - 1e-9 <= float(np.hypot(*loop.desired[0])) <= cap + 1e-9  # no leap
        loop.integrate()
        lags.append(-1.0 + 0.02 * k - float(loop.state.positions[0, 0]))
    assert lags[1] == pytest.approx(0.6 - (cap - 0.2) * DT)
    held = [lag for lag in lags if lag > 1e-9]
    assert len(held) == 40 and all(b < a for a, b in zip(held, held[1:], strict=False))
    assert lags[-1] == pytest.approx(0.0, abs=1e-12)  # then back on its track, at its pace


def test_exclusion_near_start_and_goal_at_the_episode_start(tmp_path: Path) -> None:
    r, ex = 0.1, 0.3
    start, goal = (1.0, 0.0), (-1.0, 0.0)
    rows = [
        (0, 1, 1.0 + ex + r - 0.01, 0.0),  # surface 0.29 m from the start: left out
        (25, 1, 1.0 + ex + r - 0.01, 1.0),
        (0, 2, 1.0, ex + r + 0.01),  # surface 0.31 m from the start: kept
        (25, 2, 1.0, 1.5),
        (0, 3, -1.0, -0.2),  # right at the goal: left out
        (25, 3, 0.0, -0.2),
        (25, 4, 1.0, 0.0),  # on the start later, not at the episode's start: kept
        (50, 4, 1.0, 1.0),
    ]
    rec = load_recording(write(tmp_path, rows))
    crowd = episode(rec, exclude_points=[start, goal], radius_m=r, reuse_slots=False)
    np.testing.assert_array_equal(crowd.pedestrian_ids, [2, 4])
    assert episode(rec, radius_m=r).n_pedestrians == 4  # no exclude points
    # at a later start the recording moved on: pedestrian 1 is no longer near the start
    assert 1 in episode(rec, start_s=0.8, exclude_points=[start, goal], radius_m=r).pedestrian_ids


def test_only_pedestrians_present_during_the_episode_join(tmp_path: Path) -> None:
    rows = [
        (0, 1, 0.0, 0.0),
        (25, 1, 0.5, 0.0),  # in the arena during the episode
        (0, 2, 9.0, 9.0),
        (25, 2, 9.5, 9.0),  # always outside
        (1000, 3, 0.0, 0.0),
        (1025, 3, 0.5, 0.0),  # after the episode (t = 40 s > 10 s)
    ]
    crowd = episode(load_recording(write(tmp_path, rows)))
    np.testing.assert_array_equal(crowd.pedestrian_ids, [1])


def test_slots_are_reused_after_a_free_step(tmp_path: Path) -> None:
    rows = [
        (0, 1, 0.0, 0.0),
        (25, 1, 0.1, 0.0),  # present k = 0..10
        (30, 2, 0.0, 1.0),
        (50, 2, 0.1, 1.0),  # k = 12..20: slot 0 was free at k = 11
        (55, 3, 0.0, -1.0),
        (80, 3, 0.1, -1.0),  # k = 22..32
        (75, 4, 1.0, 1.0),
        (100, 4, 1.1, 1.0),  # k = 30..40 overlaps pedestrian 3
        (105, 5, 1.0, -1.0),
        (125, 5, 1.1, -1.0),  # k = 42..50: reuses one of them
    ]
    rec = load_recording(write(tmp_path, rows))
    crowd = episode(rec)
    assert crowd.indices.size == 2 and crowd.n_pedestrians == 5
    assert episode(rec, reuse_slots=False).indices.size == 5
    _, _, act = free_run(crowd, 6.0)
    own = free_run(episode(rec, reuse_slots=False), 6.0)[2]
    np.testing.assert_array_equal(act.sum(1), own.sum(1))  # the same people, fewer slots
    # a slot never passes straight from one person to the next
    loop = Loop(crowd)
    prev = crowd.slot_pedestrian_ids()
    for _ in range(55):
        loop.step()
        ids = crowd.slot_pedestrian_ids()
        changed = ~np.isnan(prev) & ~np.isnan(ids) & (prev != ids)
        assert not changed.any()
        prev = ids


# ----------------------------------------------------------------------------- copies and determinism
def scene() -> ReplayCrowd:
    rec = load_recording(DATA / "crowds_zara02.txt")
    return replay_episode(
        rec,
        start_s=100.0,
        time_scale=0.7,
        space_scale=0.33,
        center=(7.3, 6.3),
        radius_m=0.1,
        duration_s=60.0,
        dt_s=0.15,
        arena_width_m=4.8,
        arena_height_m=4.8,
        exclude_points=[(1.8, 0.0), (-1.8, 0.0)],
        first_index=1,
    )


def test_determinism_and_no_randomness_used() -> None:
    a, b = scene(), scene()
    pa, va, aa = free_run(a, 60.0)
    pb, vb, ab = free_run(b, 60.0)
    np.testing.assert_array_equal(pa, pb)
    np.testing.assert_array_equal(va, vb)
    np.testing.assert_array_equal(aa, ab)
    assert aa.any(axis=0).all()  # every slot is used
    rng = np.random.default_rng(5)
    before = rng.bit_generator.state
    loop = Loop(a, n=a.indices.size + 1)
    loop.rng = rng
    loop.step()
    assert rng.bit_generator.state == before
    s1 = episode_start_s(np.random.default_rng(3), 10.0, 60.0)
    assert s1 == episode_start_s(np.random.default_rng(3), 10.0, 60.0) and 10.0 <= s1 <= 70.0
    assert episode_start_s(np.random.default_rng(3), 10.0, 0.0) == 10.0


def test_deepcopy_continues_identically_and_shares_the_tracks() -> None:
    crowd = scene()
    n = crowd.indices.size + 1
    loop = Loop(crowd, n=n)
    for _ in range(100):
        loop.step()
    twin = copy.deepcopy(loop)
    assert np.shares_memory(twin.crowd.xy, crowd.xy) and not np.shares_memory(
        twin.crowd.current, crowd.current
    )
    trail = []
    for _ in range(150):
        loop.step()
        trail.append((loop.state.positions.copy(), loop.state.active.copy()))
    for pos, act in trail:
        twin.step()
        np.testing.assert_array_equal(twin.state.positions, pos)
        np.testing.assert_array_equal(twin.state.active, act)


def test_inside_a_composite_crowd() -> None:
    crowd = scene()
    n = crowd.indices.size + 1
    comp = CompositeCrowd([crowd], n)
    state = make_state(n, 0.15)
    state.positions[0] = (0.3, 0.3)
    rng = np.random.default_rng(0)
    v = comp.reset(state, rng)
    assert v.shape == (n, 2) and state.active[0]
    for k in range(50):
        state.time_s = k * 0.15
        desired = comp.update(state, rng)
        state.positions += desired * 0.15
    np.testing.assert_array_equal(state.positions[0], (0.3, 0.3))


def test_stepping_with_another_dt_is_refused_and_bad_settings_are_config_errors(tmp_path: Path) -> None:
    rec = load_recording(write(tmp_path, [(0, 1, 0.0, 0.0), (25, 1, 0.5, 0.0)]))
    crowd = episode(rec)
    with pytest.raises(ValueError, match="dt"):
        crowd.update(make_state(1, dt=0.2), np.random.default_rng(0), np.zeros((1, 2)))
    for bad in (
        {"time_scale": 0.0},
        {"space_scale": -1.0},
        {"radius_m": math.nan},
        {"dt_s": 0.0},
        {"radius_m": 2.5},
        {"start_s": math.inf},
    ):
        with pytest.raises(ConfigError, match=str(rec.path)):
            episode(rec, **bad)


def test_everyone_is_parked_after_the_scheduled_duration(tmp_path: Path) -> None:
    rec = load_recording(write(tmp_path, [(0, 1, 0.0, 0.0), (2500, 1, 0.5, 0.0)]))
    loop = Loop(episode(rec, duration_s=1.0))
    for _ in range(10):
        loop.step()
    loop.update()  # k = 10: the last scheduled step
    assert loop.state.active[0]
    loop.integrate()
    loop.update()
    assert not loop.state.active[0]


def test_empty_episode(tmp_path: Path) -> None:
    rec = load_recording(write(tmp_path, [(0, 1, 50.0, 0.0), (25, 1, 51.0, 0.0)]))
    crowd = episode(rec)
    assert crowd.indices.size == 0 and crowd.n_pedestrians == 0
    Loop(crowd).step()
