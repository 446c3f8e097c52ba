"""The ego's kinematic bicycle model and the limits it takes from its SUMO vType."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class VehicleLimits:
    """Limits read back from the ego's SUMO vType."""

    length: float  # [m]
    width: float  # [m]
    height: float  # [m]
    accel: float  # [m/s^2] at full throttle
    decel: float  # [m/s^2] at full negative throttle
    max_speed: float  # [m/s]


@dataclass
class EgoState:
    """Pose of the vehicle centre in world coordinates."""

    x: float  # [m]
    y: float  # [m]
    yaw: float  # [rad] counter-clockwise from +x (east)
    speed: float  # [m/s], negative when reversing


@dataclass(frozen=True)
class BicycleModel:
    """Kinematic bicycle model: ``steer`` > 0 turns right, ``throttle`` < 0 brakes/reverses."""

    limits: VehicleLimits
    wheelbase: float  # [m]
    max_steer: float  # [rad] front wheel angle at |steer| = 1
    allow_reverse: bool = False
    max_reverse_speed: float = 2.0  # [m/s]

    def next_speed(self, speed: float, throttle: float, dt: float) -> float:
        """Speed after ``dt`` [s] of ``throttle`` in [-1, 1] [m/s]."""
        if throttle >= 0.0:
            accel = throttle * self.limits.accel
        elif speed > 0.0 or not self.allow_reverse:
            accel = throttle * self.limits.decel  # braking
        else:
            accel = throttle * self.limits.accel  # accelerating backwards
        new = speed + accel * dt
        if speed > 0.0 and new < 0.0 and not self.allow_reverse:
            new = 0.0
        low = -self.max_reverse_speed if self.allow_reverse else 0.0
        return min(max(new, low), self.limits.max_speed)

    def step(self, state: EgoState, steer: float, throttle: float, dt: float) -> EgoState:
        """Advance the pose by ``dt`` [s]; integrates at the mean of old and new speed."""
        speed = self.next_speed(state.speed, throttle, dt)
        mean_speed = 0.5 * (state.speed + speed)
        wheel_angle = -steer * self.max_steer  # positive steer = clockwise = right
        yaw_rate = mean_speed * math.tan(wheel_angle) / self.wheelbase
        yaw_mid = state.yaw + 0.5 * yaw_rate * dt
        return EgoState(
            x=state.x + mean_speed * math.cos(yaw_mid) * dt,
            y=state.y + mean_speed * math.sin(yaw_mid) * dt,
            yaw=wrap_angle(state.yaw + yaw_rate * dt),
            speed=speed,
        )


def wrap_angle(angle: float) -> float:
    """Wrap to (-pi, pi] [rad]."""
    return math.atan2(math.sin(angle), math.cos(angle))


def yaw_to_sumo_angle(yaw: float) -> float:
    """Math yaw [rad, CCW from east] -> SUMO angle [deg, clockwise from north]."""
    return (90.0 - math.degrees(yaw)) % 360.0


def sumo_angle_to_yaw(angle: float) -> float:
    """SUMO angle [deg, clockwise from north] -> math yaw [rad, CCW from east]."""
    return wrap_angle(math.radians(90.0 - angle))
