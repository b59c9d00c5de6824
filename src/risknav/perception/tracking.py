"""Multi-obstacle tracking (SPEC 4, step 5): Kuhn-Munkres association and constant-velocity Kalman filters.

Everything here is in the **world frame** (m, m/s). Tracks live in flat preallocated arrays, one row per
track. The constant-velocity model is the same along x and y and the measurement noise is isotropic, so
a track's 4x4 covariance is two identical 2x2 blocks: one ``(p_pp, p_pv, p_vv)`` triple per track serves
both axes. Predict, update, birth and death are small numba kernels around one call to
:func:`scipy.optimize.linear_sum_assignment`, so a step costs a few microseconds.

Life cycle: a detection that no track claims starts a *tentative* track (velocity zero, wide velocity
uncertainty); ``confirm_hits`` hits confirm it; a tentative track dies at its first miss, a confirmed one
after ``max_misses`` consecutive misses.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

from risknav.perception.config import PerceptionConfig
from risknav.types import FloatArray, TrackSet

_FAR = 1e9  # cost of a gated-out pair: never kept, only there to keep the assignment problem feasible

# columns of the float state
_X, _Y, _VX, _VY, _PPP, _PPV, _PVV = range(7)
# columns of the integer state
_ID, _HITS, _MISSES = range(3)


class MultiObstacleTracker:
    """Tracks obstacle centres over steps ``dt_s`` apart, world frame.

    Call :meth:`step` once per control step with that step's detections (possibly none), then read
    :meth:`track_set`. ``ids``, ``positions``, ``velocities``, ``hits``, ``misses`` and ``confirmed``
    expose every live track (tentative ones too) for inspection.
    """

    def __init__(self, config: PerceptionConfig | None = None, dt_s: float = 0.15) -> None:
        if isinstance(dt_s, bool) or not isinstance(dt_s, int | float) or not (math.isfinite(dt_s) and dt_s > 0):
            raise ValueError(f"dt_s must be a positive finite number, got {dt_s!r}")
        self.config = config if config is not None else PerceptionConfig()
        self.dt_s = float(dt_s)
        cfg = self.config
        q = cfg.acceleration_std_mps2**2
        dt = self.dt_s
        # discrete white-noise-acceleration model, per axis: process noise and the filter constants
        self._params = np.array(
            [
                dt,
                q * dt**4 / 4.0,
                q * dt**3 / 2.0,
                q * dt**2,
                cfg.measurement_std_m**2,
                cfg.initial_velocity_std_mps**2,
                cfg.max_speed_mps,
                cfg.gate_distance_m,
            ]
        )
        self._state = np.zeros((32, 7))
        self._meta = np.zeros((32, 3), dtype=np.int64)
        self._n = 0
        self._next_id = 0

    def reset(self) -> None:
        """Drop every track (a new episode); identities restart at 0."""
        self._n = 0
        self._next_id = 0

    # --- inspection ----------------------------------------------------------------------------------
    @property
    def n_tracks(self) -> int:
        """Live tracks, tentative and confirmed."""
        return self._n

    @property
    def ids(self) -> NDArray[np.int64]:
        return self._meta[: self._n, _ID].copy()

    @property
    def positions(self) -> FloatArray:
        return self._state[: self._n, _X : _Y + 1].copy()

    @property
    def velocities(self) -> FloatArray:
        return self._state[: self._n, _VX : _VY + 1].copy()

    @property
    def hits(self) -> NDArray[np.int64]:
        return self._meta[: self._n, _HITS].copy()

    @property
    def misses(self) -> NDArray[np.int64]:
        return self._meta[: self._n, _MISSES].copy()

    @property
    def confirmed(self) -> NDArray[np.bool_]:
        return np.asarray(self._meta[: self._n, _HITS] >= self.config.confirm_hits)

    # --- filtering -----------------------------------------------------------------------------------
    def predict(self) -> None:
        """Advance every track by one step of the constant-velocity model (no detection, no miss)."""
        _predict(self._state, self._n, self._params)

    def step(self, detections_world: FloatArray) -> None:
        """Predict, associate ``detections_world (K, 2)`` (m), update, then births and deaths.

        Rows with a non-finite coordinate are ignored.
        """
        z = np.asarray(detections_world, dtype=np.float64).reshape(-1, 2)
        if z.shape[0] and not np.isfinite(z).all():
            z = z[np.isfinite(z).all(axis=1)]
        z = np.ascontiguousarray(z)
        n_det = z.shape[0]
        if self._n + n_det > self._state.shape[0]:
            self._grow(self._n + n_det)
        cost = _predict_and_cost(self._state, self._n, z, self._params)
        if self._n and n_det:
            rows, cols = linear_sum_assignment(cost)
            rows = rows.astype(np.int64)
            cols = cols.astype(np.int64)
        else:
            rows = cols = np.zeros(0, dtype=np.int64)
        cfg = self.config
        self._n, self._next_id = _correct(
            self._state,
            self._meta,
            self._n,
            z,
            rows,
            cols,
            cost,
            self._params,
            cfg.confirm_hits,
            cfg.max_misses,
            self._next_id,
        )

    def _grow(self, needed: int) -> None:
        cap = max(needed, 2 * self._state.shape[0])
        state = np.zeros((cap, 7))
        meta = np.zeros((cap, 3), dtype=np.int64)
        state[: self._n] = self._state[: self._n]
        meta[: self._n] = self._meta[: self._n]
        self._state, self._meta = state, meta

    def track_set(self) -> TrackSet:
        """Confirmed tracks (world frame); also those coasting through misses when ``report_coasting``."""
        cfg = self.config
        ids, pos, vel = _export(self._state, self._meta, self._n, cfg.confirm_hits, cfg.report_coasting)
        return TrackSet(
            ids=ids,
            positions_world=pos,
            velocities_world=vel,
            radii_m=np.full(ids.shape[0], cfg.obstacle_radius_m),
        )


@njit(cache=True)
def _predict(state: FloatArray, n: int, params: FloatArray) -> None:
    dt = params[0]
    for t in range(n):
        state[t, _X] += dt * state[t, _VX]
        state[t, _Y] += dt * state[t, _VY]
        p_pp = state[t, _PPP]
        p_pv = state[t, _PPV]
        p_vv = state[t, _PVV]
        state[t, _PPP] = p_pp + 2.0 * dt * p_pv + dt * dt * p_vv + params[1]
        state[t, _PPV] = p_pv + dt * p_vv + params[2]
        state[t, _PVV] = p_vv + params[3]


@njit(cache=True)
def _predict_and_cost(state: FloatArray, n: int, z: FloatArray, params: FloatArray) -> FloatArray:
    """Predict in place; return the ``(n, K)`` centre-distance cost, ``_FAR`` beyond the gate."""
    _predict(state, n, params)
    k = z.shape[0]
    gate = params[7]
    cost = np.empty((n, k))
    for t in range(n):
        for j in range(k):
            d = math.sqrt((state[t, _X] - z[j, 0]) ** 2 + (state[t, _Y] - z[j, 1]) ** 2)
            cost[t, j] = d if d <= gate else _FAR
    return cost


@njit(cache=True)
def _correct(
    state: FloatArray,
    meta: NDArray[np.int64],
    n: int,
    z: FloatArray,
    rows: NDArray[np.int64],
    cols: NDArray[np.int64],
    cost: FloatArray,
    params: FloatArray,
    confirm_hits: int,
    max_misses: int,
    next_id: int,
) -> tuple[int, int]:
    """Kalman-update the associated tracks, age the others, delete the dead, append births."""
    r_meas = params[4]
    vmax = params[6]
    k = z.shape[0]
    hit = np.zeros(n, dtype=np.bool_)
    used = np.zeros(k, dtype=np.bool_)
    for a in range(rows.shape[0]):
        t = rows[a]
        j = cols[a]
        if cost[t, j] >= _FAR:
            continue
        hit[t] = True
        used[j] = True
        p_pp = state[t, _PPP]
        p_pv = state[t, _PPV]
        p_vv = state[t, _PVV]
        s = p_pp + r_meas
        k_p = p_pp / s
        k_v = p_pv / s
        ix = z[j, 0] - state[t, _X]
        iy = z[j, 1] - state[t, _Y]
        state[t, _X] += k_p * ix
        state[t, _Y] += k_p * iy
        vx = state[t, _VX] + k_v * ix
        vy = state[t, _VY] + k_v * iy
        speed = math.sqrt(vx * vx + vy * vy)
        if speed > vmax:
            vx *= vmax / speed
            vy *= vmax / speed
        state[t, _VX] = vx
        state[t, _VY] = vy
        state[t, _PPP] = (1.0 - k_p) * p_pp
        state[t, _PPV] = (1.0 - k_p) * p_pv
        state[t, _PVV] = p_vv - k_v * p_pv
    # age and compact
    out = 0
    for t in range(n):
        if hit[t]:
            meta[t, _HITS] += 1
            meta[t, _MISSES] = 0
        else:
            meta[t, _MISSES] += 1
        confirmed = meta[t, _HITS] >= confirm_hits
        alive = meta[t, _MISSES] < max_misses if confirmed else meta[t, _MISSES] == 0
        if alive:
            if out != t:
                state[out, :] = state[t, :]
                meta[out, :] = meta[t, :]
            out += 1
    # births
    for j in range(k):
        if used[j]:
            continue
        state[out, _X] = z[j, 0]
        state[out, _Y] = z[j, 1]
        state[out, _VX] = 0.0
        state[out, _VY] = 0.0
        state[out, _PPP] = r_meas
        state[out, _PPV] = 0.0
        state[out, _PVV] = params[5]
        meta[out, _ID] = next_id
        meta[out, _HITS] = 1
        meta[out, _MISSES] = 0
        next_id += 1
        out += 1
    return out, next_id


@njit(cache=True)
def _export(
    state: FloatArray, meta: NDArray[np.int64], n: int, confirm_hits: int, report_coasting: bool
) -> tuple[NDArray[np.int64], FloatArray, FloatArray]:
    m = 0
    for t in range(n):
        if meta[t, _HITS] >= confirm_hits and (report_coasting or meta[t, _MISSES] == 0):
            m += 1
    ids = np.empty(m, dtype=np.int64)
    pos = np.empty((m, 2))
    vel = np.empty((m, 2))
    i = 0
    for t in range(n):
        if meta[t, _HITS] >= confirm_hits and (report_coasting or meta[t, _MISSES] == 0):
            ids[i] = meta[t, _ID]
            pos[i, 0] = state[t, _X]
            pos[i, 1] = state[t, _Y]
            vel[i, 0] = state[t, _VX]
            vel[i, 1] = state[t, _VY]
            i += 1
    return ids, pos, vel
