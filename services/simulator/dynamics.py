"""Pose integration for the 13 actions and the geofence the simulator enforces.

Each action changes the yaw first, then translates (ARCHITECTURE §3): planar moves are absolute
(N, NE, …, 5 m each; the heading does not rotate them), turns change the yaw by ±30°, ascend and
descend change z by ±5 m, stop changes nothing. The geofence is the map bounds and an altitude band
above ground (default 10–150 m): a pose that would leave it is clamped onto it and the step
reports ``fenced``. The reasoner is never trusted to stay inside.
"""

from __future__ import annotations

from dataclasses import dataclass

from shared.errors import InvalidInput
from shared.geometry import Bounds, Pose4D, wrap_angle
from shared.schemas.actions import CLIMB_DELTAS, PLANAR_MOVES, YAW_DELTAS, Action

MIN_ALTITUDE_M = 10.0
MAX_ALTITUDE_M = 150.0


@dataclass(frozen=True, slots=True)
class Geofence:
    bounds: Bounds
    ground_level: float
    min_altitude_m: float = MIN_ALTITUDE_M
    max_altitude_m: float = MAX_ALTITUDE_M

    @property
    def z_min(self) -> float:
        return self.ground_level + self.min_altitude_m

    @property
    def z_max(self) -> float:
        return self.ground_level + self.max_altitude_m

    def contains(self, pose: Pose4D) -> bool:
        return self.bounds.contains(pose.x, pose.y) and self.z_min <= pose.z <= self.z_max

    def clamp(self, pose: Pose4D) -> tuple[Pose4D, bool]:
        x, y = self.bounds.clamp(pose.x, pose.y)
        z = min(max(pose.z, self.z_min), self.z_max)
        clamped = Pose4D(x, y, z, pose.yaw)
        return clamped, clamped != pose

    def check(self, pose: Pose4D, what: str = "pose") -> None:
        """Reject (not clamp) an externally given pose outside the fence."""
        if not self.bounds.contains(pose.x, pose.y):
            b = self.bounds
            raise InvalidInput(
                f"{what} ({pose.x:.1f}, {pose.y:.1f}) is outside the map bounds "
                f"x {b.x_min:.1f}..{b.x_max:.1f}, y {b.y_min:.1f}..{b.y_max:.1f}"
            )
        alt = pose.z - self.ground_level
        if not self.min_altitude_m <= alt <= self.max_altitude_m:
            band = f"{self.min_altitude_m:g}..{self.max_altitude_m:g} m"
            raise InvalidInput(f"{what} altitude {alt:.1f} m is outside {band} above ground")


def apply_action(pose: Pose4D, action: Action, fence: Geofence) -> tuple[Pose4D, bool]:
    """The pose after ``action`` and whether the geofence clamped it."""
    yaw = wrap_angle(pose.yaw + YAW_DELTAS.get(action, 0.0))
    dx, dy = PLANAR_MOVES.get(action, (0.0, 0.0))
    dz = CLIMB_DELTAS.get(action, 0.0)
    return fence.clamp(Pose4D(pose.x + dx, pose.y + dy, pose.z + dz, yaw))
