"""RGB frames of a :class:`~risknav.env.crowd_nav_env.CrowdNavEnv` (what ``env.render()`` returns).

One matplotlib figure (Agg canvas, never pyplot, so no global state) is built once and its artists are
updated in place each frame. Drawn: walls, the true obstacles (grey discs), the laser hits (red dots),
the perceived tracks (blue crosses) with the top-K slots ringed in orange and labelled with their CP,
the robot (disc, heading, dashed laser range), the goal (green star and goal radius), the current local
waypoint (purple diamond), and a status line (scenario, step, simulated time, outcome).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import EllipseCollection, LineCollection
from matplotlib.figure import Figure
from matplotlib.patches import Circle
from numpy.typing import NDArray

if TYPE_CHECKING:
    from risknav.env.crowd_nav_env import CrowdNavEnv

MAX_LABELS = 16


class Renderer:
    """Draws frames of ``(height_px, width_px, 3)`` uint8; call :meth:`close` when done."""

    def __init__(self, width_px: int = 480, height_px: int = 480, dpi: int = 100) -> None:
        self.fig = Figure(figsize=(width_px / dpi, height_px / dpi), dpi=dpi)
        self.canvas = FigureCanvasAgg(self.fig)
        ax = self.fig.add_axes((0.01, 0.01, 0.98, 0.91))
        ax.set_aspect("equal", adjustable="box")
        ax.set_xticks([])
        ax.set_yticks([])
        self.ax = ax
        self._walls_key: bytes = b""
        self.walls = LineCollection([], colors="black", linewidths=2.0)
        ax.add_collection(self.walls)
        self.obstacles = self._discs(facecolors="0.6", edgecolors="0.3", linewidths=0.5)
        self.topk = self._discs(facecolors="none", edgecolors="darkorange", linewidths=2.0)
        (self.hits,) = ax.plot([], [], ".", color="red", markersize=2.5, zorder=4)
        (self.tracks,) = ax.plot([], [], "x", color="royalblue", markersize=5, zorder=5)
        (self.goal,) = ax.plot([], [], "*", color="green", markersize=14, zorder=3)
        (self.waypoint,) = ax.plot([], [], "D", color="purple", markersize=6, zorder=3)
        self.goal_zone = Circle((0, 0), 0.2, fill=False, color="green", linestyle=":", zorder=2)
        self.robot = Circle((0, 0), 0.105, facecolor="tab:cyan", edgecolor="black", zorder=6)
        self.range_ring = Circle((0, 0), 0.6, fill=False, color="tab:cyan", linestyle="--", lw=0.8, zorder=2)
        for patch in (self.goal_zone, self.robot, self.range_ring):
            ax.add_patch(patch)
        (self.heading,) = ax.plot([], [], "-", color="black", linewidth=2, zorder=7)
        self.labels = [
            ax.text(0, 0, "", fontsize=7, color="darkorange", zorder=8, visible=False)
            for _ in range(MAX_LABELS)
        ]
        self.status = self.fig.text(0.02, 0.95, "", fontsize=9, family="monospace")

    def _discs(self, **style: object) -> EllipseCollection:
        coll = EllipseCollection(
            [],
            [],
            [],
            units="xy",
            offsets=np.zeros((0, 2)),
            offset_transform=self.ax.transData,
            zorder=3,
            **style,
        )
        self.ax.add_collection(coll)
        return coll

    def _set_walls(self, walls: NDArray[np.float64]) -> None:
        key = walls.tobytes()
        if key == self._walls_key:
            return
        self._walls_key = key
        self.walls.set_segments(list(walls.reshape(-1, 2, 2)))
        xs, ys = walls[:, [0, 2]], walls[:, [1, 3]]
        pad = 0.1
        self.ax.set_xlim(float(xs.min()) - pad, float(xs.max()) + pad)
        self.ax.set_ylim(float(ys.min()) - pad, float(ys.max()) + pad)

    @staticmethod
    def _set_discs(coll: EllipseCollection, centres: NDArray[np.float64], radii: NDArray[np.float64]) -> None:
        coll.set_offsets(centres.reshape(-1, 2))
        coll.set_widths(2.0 * radii)
        coll.set_heights(2.0 * radii)
        coll.set_angles(np.zeros(radii.shape[0]))

    def draw(self, env: CrowdNavEnv) -> NDArray[np.uint8]:
        w = env.world
        pose = w.robot_pose
        self._set_walls(w.walls)
        self._set_discs(self.obstacles, w.obstacle_positions, w.obstacle_radii)
        self.robot.set_center((pose.x, pose.y))
        self.robot.set_radius(env.robot_cfg.radius_m)
        self.range_ring.set_center((pose.x, pose.y))
        self.range_ring.set_radius(env.lidar_cfg.range_max_m)
        nose = env.robot_cfg.radius_m * 1.6
        self.heading.set_data(
            [pose.x, pose.x + nose * math.cos(pose.theta)], [pose.y, pose.y + nose * math.sin(pose.theta)]
        )
        self.goal.set_data([w.goal[0]], [w.goal[1]])
        self.goal_zone.set_center((float(w.goal[0]), float(w.goal[1])))
        self.goal_zone.set_radius(env.reward_fn.cfg.goal_radius_m)
        wp = env.reward_fn.waypoint
        self.waypoint.set_data([wp[0]], [wp[1]])
        scan = env.last_scan
        if scan is not None:
            r = np.asarray(scan.ranges_m)
            ok = np.isfinite(r) & (r > 0)
            a = scan.angles_rad()[ok] + pose.theta
            self.hits.set_data(pose.x + r[ok] * np.cos(a), pose.y + r[ok] * np.sin(a))
        else:
            self.hits.set_data([], [])
        tracks = env.last_tracks
        self.tracks.set_data(tracks.positions_world[:, 0], tracks.positions_world[:, 1])
        idx = env.last_topk.indices if len(tracks) else np.zeros(0, np.intp)
        self._set_discs(self.topk, tracks.positions_world[idx], tracks.radii_m[idx] + 0.04)
        for i, label in enumerate(self.labels):
            if i < idx.shape[0]:
                x, y = tracks.positions_world[idx[i]]
                label.set_position((float(x) + 0.07, float(y) + 0.07))
                label.set_text(f"{float(env.last_topk.cp[i]):.2f}")
                label.set_visible(True)
            else:
                label.set_visible(False)
        self.status.set_text(
            f"{env.scenario.name}  step {env.steps}  t={w.time_s:6.2f} s  {env.outcome.value}"
        )
        self.canvas.draw()
        frame = np.asarray(self.canvas.buffer_rgba())[:, :, :3]
        return np.ascontiguousarray(frame, dtype=np.uint8)

    def close(self) -> None:
        self.fig.clear()
