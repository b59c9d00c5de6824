"""Multi-obstacle tracking (SPEC 4, step 5): Kuhn-Munkres association and constant-velocity Kalman filters.

Everything here is in the **world frame** (m, m/s). Tracks live in flat preallocated arrays, one row per
track. The constant-velocity model is the same along x and y and the measurement noise is isotropic, so
a track's 4x4 covariance is two identical 2x2 blocks: one ``(p_pp, p_pv, p_vv)`` triple per track serves
both axes. Predict, update, birth and death are small numba kernels around
:func:`scipy.optimize.linear_sum_assignment` (called only when detections compete for tracks), and they
write into preallocated arrays, so a step costs a few microseconds.

Life cycle: a detection that no track claims starts a *tentative* track (velocity zero, wide velocity
uncertainty); ``confirm_hits`` hits confirm it; a tentative track dies at its first miss, a confirmed one
after ``max_misses`` consecutive misses.

Radius (``radius_mode="estimate"``): each track also carries a radius estimate and its variance, a scalar
Kalman filter (a random walk of ``radius_process_std_m`` per step) started from the prior
``obstacle_radius_m`` (variance ``radius_prior_std_m^2``) and updated with each associated detection's
free-fit radius, weighted by how well that fit determines it, robust to outliers and clipped to
``[min_radius_m, max_radius_m]``. A detection's centre was fitted with its own radius; before gating and
updating it is moved to the track's radius along ``dc/dr`` (the centre moves away from the sensor as the
radius grows), and a change of the track's radius moves the track's centre the same way, so that it is
not read as motion. In ``"nominal"`` mode every radius is ``obstacle_radius_m``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

from risknav.perception.config import PerceptionConfig
from risknav.perception.fitting import rescaled_radius_variance
from risknav.types import FloatArray, TrackSet

_NO_PAIRS = np.zeros(0, dtype=np.intp)
_EMPTY = TrackSet.empty()
_FAR = 1e9  # cost of a gated-out pair: never kept, only there to keep the assignment problem feasible

# columns of the float state (_R, _PR: radius estimate and its variance)
_X, _Y, _VX, _VY, _PPP, _PPV, _PVV, _R, _PR = range(9)
_NF = 9
# columns of a detection's radius record: radius the centre was fitted with, free-fit radius and its
# variance (inf: no radius information), centre shift per metre of radius (world frame), chord (0: the
# variance holds at any radius)
_RD, _RF, _RV, _GX, _GY, _RC = range(6)
_NR = 6
# columns of a reported track: x, y, vx, vy, radius
_NO = 5
# columns of the integer state
_ID, _HITS, _MISSES = range(3)


class MultiObstacleTracker:
    """Tracks obstacle centres over steps ``dt_s`` apart, world frame.

    Call :meth:`step` once per control step with that step's detections (possibly none), then read
    :meth:`track_set`. ``ids``, ``positions``, ``velocities``, ``hits``, ``misses`` and ``confirmed``
    expose every live track (tentative ones too) for inspection.
    """

    def __init__(self, config: PerceptionConfig | None = None, dt_s: float = 0.15) -> None:
        if (
            isinstance(dt_s, bool)
            or not isinstance(dt_s, int | float)
            or not (math.isfinite(dt_s) and dt_s > 0)
        ):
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
                0.0,  # unused (measurement noise comes with each detection)
                cfg.initial_velocity_std_mps**2,
                cfg.max_speed_mps,
                cfg.gate_distance_m,
                cfg.radius_prior_std_m**2,
                cfg.radius_process_std_m**2 if cfg.estimates_radius else 0.0,
                cfg.min_radius_m if cfg.estimates_radius else -math.inf,
                cfg.max_radius_m if cfg.estimates_radius else math.inf,
                cfg.prior_radius_m,
                1.0 if cfg.estimates_radius else 0.0,
            ]
        )
        self._ints = np.array([cfg.confirm_hits, cfg.max_misses, int(cfg.report_coasting)], dtype=np.int64)
        self._state = np.zeros((32, _NF))
        self._meta = np.zeros((32, 3), dtype=np.int64)
        # reused work and output arrays (a compiled function writes into them rather than returning new ones)
        self._z = np.zeros((32, 2))
        self._zr = np.zeros((32, _NR))
        self._var = np.zeros(32)
        self._cost = np.zeros((32, 32))
        self._out_ids = np.zeros(32, dtype=np.int64)
        self._out_state = np.zeros((32, _NO))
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
    def radii(self) -> FloatArray:
        """Every live track's radius estimate (m); the nominal radius in ``"nominal"`` mode."""
        return self._state[: self._n, _R].copy()

    @property
    def radius_stds(self) -> FloatArray:
        """Standard deviation (m) of every live track's radius estimate (0 in ``"nominal"`` mode)."""
        return np.sqrt(self._state[: self._n, _PR])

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

    def step(
        self,
        detections_world: FloatArray,
        variances_m2: FloatArray | None = None,
        radii_m: FloatArray | None = None,
        radius_variances_m2: FloatArray | None = None,
    ) -> None:
        """Predict, associate ``detections_world (K, 2)`` (m), update, then births and deaths.

        ``variances_m2 (K,)`` is each detection's measurement variance per axis (m^2), at least
        ``measurement_std_m ** 2`` (the default). ``radii_m (K,)`` are measured radii (m) with variances
        ``radius_variances_m2 (K,)`` (m^2, default ``measurement_std_m ** 2``); without them the tracks
        keep their radius (``"estimate"`` mode; ``"nominal"`` mode ignores both). Rows with a non-finite
        coordinate or variance are ignored.
        """
        z = np.asarray(detections_world, dtype=np.float64).reshape(-1, 2)
        k = z.shape[0]
        floor = self.config.measurement_std_m**2

        def per_row(values: FloatArray | None, default: float, name: str) -> FloatArray:
            if values is None:
                return np.full(k, default)
            out = np.asarray(values, dtype=np.float64).reshape(-1)
            if out.shape[0] != k:
                raise ValueError(f"{out.shape[0]} {name} for {k} detections")
            return out

        var = np.maximum(per_row(variances_m2, floor, "variances"), floor)
        zr = np.zeros((k, _NR))
        zr[:, _RD] = np.nan  # no shift: the detection's centre is taken as is
        if radii_m is None:
            zr[:, _RF] = np.nan
            zr[:, _RV] = np.inf
        else:
            zr[:, _RF] = per_row(radii_m, 0.0, "radii")
            zr[:, _RV] = np.maximum(per_row(radius_variances_m2, floor, "radius variances"), 1e-12)
        ok = np.isfinite(z).all(axis=1) & np.isfinite(var)
        if radii_m is not None:
            ok &= np.isfinite(zr[:, _RF]) & (zr[:, _RF] > 0) & ~np.isnan(zr[:, _RV])
        self.step_trusted(
            np.ascontiguousarray(z[ok]), np.ascontiguousarray(var[ok]), np.ascontiguousarray(zr[ok])
        )

    def step_trusted(self, z: FloatArray, var: FloatArray, zr: FloatArray | None = None) -> None:
        """:meth:`step` without input checks: ``z (K, 2)``, ``var (K,)`` and (optional) the radius records
        ``zr (K, 6)`` (fitted radius or nan, free-fit radius, its variance or inf, shift ``dc/dr``, chord or
        0) C-contiguous float64."""
        k = z.shape[0]
        self._reserve(k)
        self._z[:k] = z
        self._var[:k] = var
        if zr is None:
            self._zr[:k, _RD] = np.nan
            self._zr[:k, _RF] = np.nan
            self._zr[:k, _RV] = np.inf
            self._zr[:k, _GX:] = 0.0
        else:
            self._zr[:k] = zr
        self._associate(k, _prepare(self._state, self._n, self._z, self._zr, k, self._params, self._cost))

    def step_robot_frame(
        self, det: FloatArray, k: int, x: float, y: float, theta: float, fit_gain: float
    ) -> TrackSet:
        """:meth:`step` on the segmentation kernel's rows (robot frame) seen from pose ``(x, y, theta)``.

        The first ``k`` rows of ``det`` hold ``cx, cy, first, last, n_points, fit_rms, radius, fit_radius,
        fit_radius_var, gx, gy, chord`` (:data:`~risknav.perception.kernel.DET_COLUMNS`); a detection's
        measurement variance is
        ``measurement_std_m**2 + (fit_gain * fit_rms)**2 / n_points``. Returns :meth:`track_set`.
        """
        self._reserve(k)
        # one compiled call: the detections into the world frame, gating, and (when no two detections
        # compete for a track, the usual case) the Kalman update and the export
        conflict, n, next_id, m = _step_robot_frame(
            det,
            k,
            x,
            y,
            theta,
            self.config.measurement_std_m,
            fit_gain,
            self._z,
            self._zr,
            self._var,
            self._state,
            self._meta,
            self._n,
            self._params,
            self._cost,
            self._ints,
            self._next_id,
            self._out_ids,
            self._out_state,
        )
        if conflict:
            return self._associate(k, True, export=True)
        self._n, self._next_id = n, next_id
        return self._reported(m)

    def _reserve(self, k: int) -> None:
        if self._n + k > self._state.shape[0]:
            self._grow(self._n + k)
        if k > self._z.shape[0] or self._cost.shape != (self._state.shape[0], self._z.shape[0]):
            cap_k = max(k, self._z.shape[0])
            self._z = np.zeros((cap_k, 2))
            self._zr = np.zeros((cap_k, _NR))
            self._var = np.zeros(cap_k)
            self._cost = np.zeros((self._state.shape[0], cap_k))

    def _associate(self, k: int, conflict: bool, export: bool = False) -> TrackSet:
        """Kuhn-Munkres where detections compete for tracks, then the Kalman update and the life cycle.

        Without competition (each gated pair alone in its row and column) the optimal assignment is the
        set of gated pairs itself, which the compiled update reads straight from the cost matrix.
        """
        n = self._n
        if conflict:
            rows, cols = linear_sum_assignment(self._cost[:n, :k])
        else:
            rows = cols = _NO_PAIRS
        self._n, self._next_id, m = _correct(
            self._state,
            self._meta,
            n,
            self._z,
            self._zr,
            self._var,
            k,
            rows,
            cols,
            conflict,
            self._cost,
            self._params,
            self._ints,
            self._next_id,
            self._out_ids,
            self._out_state,
            export,
        )
        return self._reported(m) if export else _EMPTY

    def _grow(self, needed: int) -> None:
        cap = max(needed, 2 * self._state.shape[0])
        state = np.zeros((cap, _NF))
        meta = np.zeros((cap, 3), dtype=np.int64)
        state[: self._n] = self._state[: self._n]
        meta[: self._n] = self._meta[: self._n]
        self._state, self._meta = state, meta
        self._out_ids = np.zeros(cap, dtype=np.int64)
        self._out_state = np.zeros((cap, _NO))
        self._cost = np.zeros((cap, self._z.shape[0]))

    def track_set(self) -> TrackSet:
        """Confirmed tracks (world frame); also those coasting through misses when ``report_coasting``."""
        m = _export(self._state, self._meta, self._n, self._ints, self._out_ids, self._out_state)
        return self._reported(m)

    def _reported(self, m: int) -> TrackSet:
        """A :class:`TrackSet` (fresh arrays) of the first ``m`` exported rows."""
        if m == 0:
            return TrackSet.empty()
        return TrackSet(
            ids=self._out_ids[:m].copy(),
            positions_world=self._out_state[:m, 0:2].copy(),
            velocities_world=self._out_state[:m, 2:4].copy(),
            radii_m=self._out_state[:m, 4].copy(),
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
        state[t, _PR] += params[9]


@njit(cache=True)
def _prepare(
    state: FloatArray, n: int, z: FloatArray, zr: FloatArray, k: int, params: FloatArray, cost: FloatArray
) -> bool:
    """Predict in place; fill ``cost[:n, :k]`` with centre distances (``_FAR`` beyond the gate), each
    detection's centre moved to the track's radius (along ``dc/dr``) first.

    Returns whether any detection or track has more than one gated partner (then the assignment needs
    solving).
    """
    _predict(state, n, params)
    gate = params[7]
    conflict = False
    col_count = np.zeros(k, dtype=np.int64)
    for t in range(n):
        row_count = 0
        for j in range(k):
            zx, zy = _shifted(z, zr, j, state[t, _R])
            d = math.sqrt((state[t, _X] - zx) ** 2 + (state[t, _Y] - zy) ** 2)
            if d <= gate:
                cost[t, j] = d
                row_count += 1
                col_count[j] += 1
            else:
                cost[t, j] = _FAR
        if row_count > 1:
            conflict = True
    for j in range(k):
        if col_count[j] > 1:
            conflict = True
    return conflict


@njit(cache=True)
def _shifted(z: FloatArray, zr: FloatArray, j: int, radius: float) -> tuple[float, float]:
    """Detection ``j``'s centre for a disc of ``radius`` (linearised: the centre moves along ``dc/dr``)."""
    dr = radius - zr[j, _RD]
    if not math.isfinite(dr):
        return z[j, 0], z[j, 1]
    return z[j, 0] + dr * zr[j, _GX], z[j, 1] + dr * zr[j, _GY]


@njit(cache=True)
def _step_robot_frame(
    det: FloatArray,
    k: int,
    x: float,
    y: float,
    theta: float,
    floor_std: float,
    gain: float,
    z: FloatArray,
    zr: FloatArray,
    var: FloatArray,
    state: FloatArray,
    meta: NDArray[np.int64],
    n: int,
    params: FloatArray,
    cost: FloatArray,
    ints: NDArray[np.int64],
    next_id: int,
    out_ids: NDArray[np.int64],
    out_state: FloatArray,
) -> tuple[bool, int, int, int]:
    """Robot-frame kernel rows to world-frame detections, their variances and radius records, then
    :func:`_prepare`; then, unless detections compete for tracks (``conflict``: the caller solves the
    assignment and calls :func:`_correct`), :func:`_correct` with the export. Returns ``conflict`` and,
    without one, the new track count, the next id and the reported count."""
    c = math.cos(theta)
    s = math.sin(theta)
    for j in range(k):
        z[j, 0] = x + c * det[j, 0] - s * det[j, 1]
        z[j, 1] = y + s * det[j, 0] + c * det[j, 1]
        var[j] = floor_std * floor_std + (gain * det[j, 5]) ** 2 / max(det[j, 4], 1.0)
        zr[j, _RD] = det[j, 6]
        zr[j, _RF] = det[j, 7]
        zr[j, _RV] = det[j, 8]
        zr[j, _GX] = c * det[j, 9] - s * det[j, 10]
        zr[j, _GY] = s * det[j, 9] + c * det[j, 10]
        zr[j, _RC] = det[j, 11]
    conflict = _prepare(state, n, z, zr, k, params, cost)
    if conflict:
        return True, n, next_id, 0
    n, next_id, m = _correct(
        state,
        meta,
        n,
        z,
        zr,
        var,
        k,
        _NO_PAIRS,  # a global array: numba compiles it in as a constant
        _NO_PAIRS,
        False,
        cost,
        params,
        ints,
        next_id,
        out_ids,
        out_state,
        True,
    )
    return False, n, next_id, m


@njit(cache=True)
def _correct(
    state: FloatArray,
    meta: NDArray[np.int64],
    n: int,
    z: FloatArray,
    zr: FloatArray,
    var: FloatArray,
    k: int,
    rows: NDArray[np.intp],
    cols: NDArray[np.intp],
    solved: bool,
    cost: FloatArray,
    params: FloatArray,
    ints: NDArray[np.int64],
    next_id: int,
    out_ids: NDArray[np.int64],
    out_state: FloatArray,
    export: bool,
) -> tuple[int, int, int]:
    """Kalman-update the associated tracks (radius first, then the centre moved to the new radius), age
    the others, delete the dead, append births, and (with ``export``) write the reported tracks into
    ``out_ids, out_state``.

    Pairs come from ``rows, cols`` when the assignment was ``solved``, else from the gated entries of
    ``cost`` (each then alone in its row and column). Returns the new track count, the next id and the
    number of reported tracks.
    """
    confirm_hits = ints[0]
    max_misses = ints[1]
    vmax = params[6]
    hit = np.zeros(n, dtype=np.bool_)
    used = np.zeros(k, dtype=np.bool_)
    n_pairs = rows.shape[0] if solved else n * k
    for a in range(n_pairs):
        t = int(rows[a]) if solved else a // max(k, 1)
        j = int(cols[a]) if solved else a - t * k
        if cost[t, j] >= _FAR:
            continue
        hit[t] = True
        used[j] = True
        r_before = state[t, _R]
        _update_radius(state, t, zr, j, params)
        if math.isfinite(zr[j, _RD]):
            # the track's centre was estimated with the old radius: move it with the radius (along this
            # detection's dc/dr), so that a radius correction does not read as motion
            state[t, _X] += (state[t, _R] - r_before) * zr[j, _GX]
            state[t, _Y] += (state[t, _R] - r_before) * zr[j, _GY]
        zx, zy = _shifted(z, zr, j, state[t, _R])
        p_pp = state[t, _PPP]
        p_pv = state[t, _PPV]
        p_vv = state[t, _PVV]
        s = p_pp + var[j]
        k_p = p_pp / s
        k_v = p_pv / s
        ix = zx - state[t, _X]
        iy = zy - state[t, _Y]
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
                for c in range(_NF):
                    state[out, c] = state[t, c]
                for c in range(3):
                    meta[out, c] = meta[t, c]
            out += 1
    # births
    for j in range(k):
        if used[j]:
            continue
        _birth_radius(state, out, zr, j, params)
        state[out, _X], state[out, _Y] = _shifted(z, zr, j, state[out, _R])
        state[out, _VX] = 0.0
        state[out, _VY] = 0.0
        state[out, _PPP] = var[j]
        state[out, _PPV] = 0.0
        state[out, _PVV] = params[5]
        meta[out, _ID] = next_id
        meta[out, _HITS] = 1
        meta[out, _MISSES] = 0
        next_id += 1
        out += 1
    m = _export(state, meta, out, ints, out_ids, out_state) if export else 0
    return out, next_id, m


@njit(cache=True)
def _export(
    state: FloatArray,
    meta: NDArray[np.int64],
    n: int,
    ints: NDArray[np.int64],
    out_ids: NDArray[np.int64],
    out_state: FloatArray,
) -> int:
    """Write the reported tracks (confirmed; coasting ones only with ``report_coasting``); their count."""
    confirm_hits = ints[0]
    coasting = ints[2] != 0
    m = 0
    for t in range(n):
        if meta[t, _HITS] >= confirm_hits and (coasting or meta[t, _MISSES] == 0):
            out_ids[m] = meta[t, _ID]
            out_state[m, 0] = state[t, _X]
            out_state[m, 1] = state[t, _Y]
            out_state[m, 2] = state[t, _VX]
            out_state[m, 3] = state[t, _VY]
            out_state[m, 4] = state[t, _R]
            m += 1
    return m


@njit(cache=True)
def _fit_variance(zr: FloatArray, j: int, radius: float, p: float) -> float:
    """Detection ``j``'s free-fit radius variance for updating a radius estimate ``radius`` of variance
    ``p`` (:func:`~risknav.perception.fitting.rescaled_radius_variance`)."""
    return rescaled_radius_variance(zr[j, _RV], zr[j, _RC], zr[j, _RF], radius, p)  # type: ignore[no-any-return]


@njit(cache=True)
def _update_radius(state: FloatArray, t: int, zr: FloatArray, j: int, params: FloatArray) -> None:
    """Scalar Kalman update of track ``t``'s radius with detection ``j``'s free fit (none when its variance
    is not finite), robust to outliers (an innovation beyond 3 sigma counts as if at 3 sigma), then
    clipped to the bounds ``params[10:12]``."""
    r_fit = zr[j, _RF]
    if params[13] < 0.5 or not (math.isfinite(r_fit) and math.isfinite(zr[j, _RV])):
        return
    p = state[t, _PR]
    r_var = _fit_variance(zr, j, state[t, _R], p)
    nu = r_fit - state[t, _R]
    s = p + r_var
    if nu * nu > 9.0 * s:  # a partial or disturbed arc: trust it no more than a 3 sigma innovation
        s = nu * nu / 9.0
    gain = p / s
    state[t, _R] = min(max(state[t, _R] + gain * nu, params[10]), params[11])
    state[t, _PR] = (1.0 - gain) * p


@njit(cache=True)
def _birth_radius(state: FloatArray, t: int, zr: FloatArray, j: int, params: FloatArray) -> None:
    """A new track's radius: the prior ``params[12]`` (variance ``params[8]``) updated with detection
    ``j``'s free fit, i.e. the radius its centre was fitted with."""
    state[t, _R] = params[12]
    state[t, _PR] = params[8] if params[13] > 0.5 else 0.0
    if params[13] < 0.5:
        return
    if math.isfinite(zr[j, _RF]) and math.isfinite(zr[j, _RV]):
        r_var = _fit_variance(zr, j, state[t, _R], state[t, _PR])
        gain = state[t, _PR] / (state[t, _PR] + r_var)
        state[t, _R] = min(max(state[t, _R] + gain * (zr[j, _RF] - state[t, _R]), params[10]), params[11])
        state[t, _PR] *= 1.0 - gain
