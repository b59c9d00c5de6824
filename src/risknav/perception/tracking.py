"""Multi-obstacle tracking (SPEC 4, step 5): Kuhn-Munkres association and constant-velocity Kalman filters.

Everything here is in the **world frame** (m, m/s). Tracks live in flat arrays, one row per track. The
constant-velocity model is the same along x and y and the measurement noise is isotropic, so a track's
4x4 covariance is two identical 2x2 blocks: one ``(p_pp, p_pv, p_vv)`` triple per track serves both axes,
and predict/update are a handful of vectorised scalar operations, whatever the number of tracks.

Life cycle: a detection no track claims starts a *tentative* track (velocity zero, wide velocity
uncertainty); ``confirm_hits`` hits confirm it; a tentative track dies at its first miss and a confirmed
one after ``max_misses`` consecutive misses.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

from risknav.perception.config import PerceptionConfig
from risknav.types import FloatArray, TrackSet

_FAR = 1e6


class MultiObstacleTracker:
    """Tracks obstacle centres over steps ``dt_s`` apart, world frame.

    Call :meth:`step` once per control step with that step's detections (possibly none), then read
    :meth:`track_set`.
    """

    def __init__(self, config: PerceptionConfig | None = None, dt_s: float = 0.15) -> None:
        if not (isinstance(dt_s, int | float) and np.isfinite(dt_s) and dt_s > 0):
            raise ValueError(f"dt_s must be a positive finite number, got {dt_s!r}")
        self.config = config if config is not None else PerceptionConfig()
        self.dt_s = float(dt_s)
        q = self.config.acceleration_std_mps2**2
        dt = self.dt_s
        # discrete white-noise-acceleration process noise, per axis
        self._q_pp = q * dt**4 / 4.0
        self._q_pv = q * dt**3 / 2.0
        self._q_vv = q * dt**2
        self._r = self.config.measurement_std_m**2
        self.reset()

    def reset(self) -> None:
        """Drop every track (a new episode); identities restart at 0."""
        self.ids = np.zeros(0, dtype=np.int64)
        self.positions = np.zeros((0, 2))
        self.velocities = np.zeros((0, 2))
        self.cov = np.zeros((0, 3))  # p_pp, p_pv, p_vv (shared by the x and y axes)
        self.hits = np.zeros(0, dtype=np.int64)
        self.misses = np.zeros(0, dtype=np.int64)
        self._next_id = 0

    @property
    def confirmed(self) -> NDArray[np.bool_]:
        """Which tracks are confirmed."""
        return np.asarray(self.hits >= self.config.confirm_hits)

    def predict(self) -> None:
        """Advance every track by one step of the constant-velocity model."""
        dt = self.dt_s
        self.positions = self.positions + dt * self.velocities
        p_pp, p_pv, p_vv = self.cov[:, 0], self.cov[:, 1], self.cov[:, 2]
        self.cov = np.stack(
            (
                p_pp + 2.0 * dt * p_pv + dt * dt * p_vv + self._q_pp,
                p_pv + dt * p_vv + self._q_pv,
                p_vv + self._q_vv,
            ),
            axis=1,
        )

    def step(self, detections_world: FloatArray) -> None:
        """Predict, associate ``detections_world (K, 2)`` (m), update, then birth and death.

        Rows with a non-finite coordinate are ignored.
        """
        z = np.asarray(detections_world, dtype=np.float64).reshape(-1, 2)
        if z.shape[0] and not np.isfinite(z).all():
            z = z[np.isfinite(z).all(axis=1)]
        self.predict()
        n_tracks, n_det = self.positions.shape[0], z.shape[0]
        track_hit = np.zeros(n_tracks, dtype=np.bool_)
        det_used = np.zeros(n_det, dtype=np.bool_)
        if n_tracks and n_det:
            diff = self.positions[:, None, :] - z[None, :, :]
            cost = np.sqrt(np.einsum("tkc,tkc->tk", diff, diff))
            gate = self.config.gate_distance_m
            rows, cols = linear_sum_assignment(np.where(cost <= gate, cost, _FAR))
            keep = cost[rows, cols] <= gate
            rows, cols = rows[keep], cols[keep]
            self._update(rows, z[cols])
            track_hit[rows] = True
            det_used[cols] = True
        self.hits = np.where(track_hit, self.hits + 1, self.hits)
        self.misses = np.where(track_hit, 0, self.misses + 1)
        alive = np.where(self.confirmed, self.misses < self.config.max_misses, self.misses == 0)
        if not alive.all():
            self._select(alive)
        if n_det and not det_used.all():
            self._birth(z[~det_used])

    def _update(self, rows: NDArray[np.intp], z: FloatArray) -> None:
        p_pp, p_pv, p_vv = self.cov[rows, 0], self.cov[rows, 1], self.cov[rows, 2]
        s = p_pp + self._r
        k_p = p_pp / s
        k_v = p_pv / s
        innovation = z - self.positions[rows]
        self.positions[rows] += k_p[:, None] * innovation
        vel = self.velocities[rows] + k_v[:, None] * innovation
        speed = np.hypot(vel[:, 0], vel[:, 1])
        vmax = self.config.max_speed_mps
        vel *= np.minimum(1.0, vmax / np.maximum(speed, 1e-12))[:, None]
        self.velocities[rows] = vel
        self.cov[rows] = np.stack(((1.0 - k_p) * p_pp, (1.0 - k_p) * p_pv, p_vv - k_v * p_pv), axis=1)

    def _select(self, keep: NDArray[np.bool_]) -> None:
        self.ids = self.ids[keep]
        self.positions = self.positions[keep]
        self.velocities = self.velocities[keep]
        self.cov = self.cov[keep]
        self.hits = self.hits[keep]
        self.misses = self.misses[keep]

    def _birth(self, z: FloatArray) -> None:
        k = z.shape[0]
        new_ids = np.arange(self._next_id, self._next_id + k, dtype=np.int64)
        self._next_id += k
        cov = np.empty((k, 3))
        cov[:, 0] = self._r
        cov[:, 1] = 0.0
        cov[:, 2] = self.config.initial_velocity_std_mps**2
        self.ids = np.concatenate((self.ids, new_ids))
        self.positions = np.concatenate((self.positions, z))
        self.velocities = np.concatenate((self.velocities, np.zeros((k, 2))))
        self.cov = np.concatenate((self.cov, cov))
        self.hits = np.concatenate((self.hits, np.ones(k, dtype=np.int64)))
        self.misses = np.concatenate((self.misses, np.zeros(k, dtype=np.int64)))

    def track_set(self) -> TrackSet:
        """Confirmed tracks (world frame), also those coasting through a miss when ``report_coasting``."""
        mask = self.confirmed
        if not self.config.report_coasting:
            mask = mask & (self.misses == 0)
        if not mask.any():
            return TrackSet.empty()
        return TrackSet(
            ids=self.ids[mask],
            positions_world=self.positions[mask],
            velocities_world=self.velocities[mask],
            radii_m=np.full(int(mask.sum()), self.config.obstacle_radius_m),
        )
