"""An emergency-brake shield for privileged students: a rule on the student's own inputs
that brakes when its action would not stop in time (automatic emergency braking, the
safety layer of production driver assistance; the "shielding" of safe RL, Alshiekh et
al. 2018).

The shield reads the observation the student acts on (``--obs kinematics`` with the
``affordances`` extra): the speed, the lead vehicle's gap and speed difference, and the
light ahead with its stop line's distance. It changes only the throttle, and only to
brake harder:

- **Lead vehicle.** When the ego closes on it, the deceleration that stops the closing
  ``FOLLOW_MARGIN`` behind it is ``closing^2 / (2 (gap - FOLLOW_MARGIN))``.
- **Light.** When it says stop (red; amber while the ego can still stop at its full
  brake), the deceleration that stops the ego ``STOP_MARGIN`` before the line is
  ``speed^2 / (2 (distance - STOP_MARGIN))``; a red line the ego cannot stop before
  even at 1.5 times its full brake is left to the student (braking then would leave it
  in the junction).

- **A vehicle or walker on the driving line** (rule set ``brake_path``, for a student
  with the ``path_obstacle`` extra): as for the lead vehicle, with the nearest one
  within 1.6 m of the route's driving line, whichever lane it is on (a car crossing the
  path in a junction, or cutting in), as the scripted driver follows.
- **Standing** (rule set ``brake_hold``: ``brake_path``, and this): within ``HOLD_ZONE``
  of the margin behind a vehicle or walker ahead (on its lane or on the driving line) it
  holds the brake even when the ego no longer closes on it, so a stopped ego does not
  creep into a queue or a car crossing its path; it goes once the gap opens.
- **Giving way** (rule set ``brake_yield`` only): when the junction ahead is not clear
  for the path's move (the ``give_way`` affordance), the deceleration that stops the
  ego ``STOP_MARGIN`` before the end of its lane (``junction_distance``), as the
  scripted driver waits at the stop line; a junction it cannot stop before even at
  1.5 times its full brake, or one it is already inside, is left to the student.

Above ``TRIGGER`` [m/s^2] (the scripted driver brakes at 3) the throttle becomes at most
``-needed / full brake`` (full brake: the ego's ``decel``). Within ``HOLD_ZONE`` of either
stop point (a red line, or the margin behind a vehicle it still closes on) it is at most
``-HOLD``, so the ego does not creep over. Otherwise the student drives alone.
``evaluate.py benchmark --shield [RULES]`` applies it, :data:`RULES` ``brake`` (the lead
vehicle and the light; the default), ``brake_yield`` (also giving way), ``brake_path``
(also what is on the driving line) or ``brake_hold`` (``brake_path``, holding while
standing close behind); a camera student has no such inputs, and asking for
it there is an error.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from urbandrive.affordances import AFFORDANCES, PATH_SCALE, RANGE, SCALE
from urbandrive.errors import ConfigError

TRIGGER = 2.5  # [m/s^2] the shield brakes when stopping needs more than this
FOLLOW_MARGIN = 2.0  # [m] bumper gap the shield keeps to a vehicle ahead
STOP_MARGIN = 1.0  # [m] the front bumper stops this far before a red stop line
LEAST_ROOM = 0.25  # [m] the least distance a deceleration is computed over
TOO_LATE = 1.5  # a red line needing this times the full brake is left to the student
HOLD_ZONE = 0.5  # [m] this close to a stop point the shield holds the brake
HOLD = 0.5  # the throttle held there is at most -HOLD
RULES = ("brake", "brake_yield", "brake_path", "brake_hold")  # the rule sets (module docstring)


@dataclass(frozen=True)
class BrakeShield:
    """Where the shield's inputs are in the observation, and the ego's full brake."""

    affordances: int  # index of the affordances extra's first value
    full_brake: float  # [m/s^2] the ego's deceleration at throttle -1
    give_way: bool = False  # also stop before a junction that is not clear
    path_obstacle: int | None = None  # index of the path_obstacle extra (brake_path)
    hold_standing: bool = False  # hold close behind an obstacle even when not closing

    @classmethod
    def for_env_config(cls, config: dict[str, Any], rules: str = "brake") -> BrakeShield:
        """The shield of ``rules`` (:data:`RULES`) for an env config; a clear error when
        its observation lacks the inputs it reads."""
        if rules not in RULES:
            raise ConfigError(f"the shield's rules are one of {', '.join(RULES)}, got"
                              f" {rules!r}")
        from urbandrive.agents.perception import observation_slots

        observation = config.get("observation", {})
        extras = list(observation.get("latent_extras", []))
        if observation.get("type") != "kinematics" or "affordances" not in extras:
            raise ConfigError("--shield reads the lead vehicle and the light from the"
                              " observation: it needs --obs kinematics with the affordances"
                              f" extra (this run: {observation.get('type')}, extras {extras})")
        starts, position = {}, 0
        for name, size in observation_slots(extras, int(config.get("route", {}).get(
                "points", 3)), kinematics=True):
            starts[name] = position
            position += size
        on_path = rules in ("brake_path", "brake_hold")
        if on_path and "path_obstacle" not in starts:
            raise ConfigError(f"--shield {rules} reads the path_obstacle extra; this run's"
                              f" student does not see it (extras {extras})")
        brake = float(config.get("ego", {}).get("vtype", {}).get("decel", 4.5))
        return cls(starts["affordances"], brake, give_way=rules == "brake_yield",
                   path_obstacle=starts["path_obstacle"] if on_path else None,
                   hold_standing=rules == "brake_hold")

    def needed(self, observation: np.ndarray) -> tuple[float, bool]:
        """[m/s^2] the deceleration the lead vehicle or the light calls for (0: none),
        and whether the ego is within HOLD_ZONE of a stop point it must keep."""
        speed = float(observation[0])  # [m/s]
        values = observation[self.affordances:self.affordances + len(AFFORDANCES)] / SCALE
        named = dict(zip(AFFORDANCES, values.tolist(), strict=True))
        needed, hold = 0.0, False
        closing = -named["lead_speed"]  # [m/s] the lead's speed less the ego's, negated
        obstacles = [(named["lead_gap"], closing)]  # [m], [m/s]
        if self.path_obstacle is not None:
            gap, relative = (observation[self.path_obstacle:self.path_obstacle + 2]
                             / PATH_SCALE).tolist()  # [m], [m/s]
            obstacles.append((gap, -relative))
        for gap, closes in obstacles:
            if gap >= RANGE - 1e-3:
                continue
            room = gap - FOLLOW_MARGIN  # [m]
            if closes > 0:
                needed = max(needed, closes ** 2 / (2.0 * max(room, LEAST_ROOM)))
            hold = hold or (room < HOLD_ZONE and (closes > 0 or self.hold_standing))
        distance = named["stop_distance"]  # [m] to the light's stop line
        if distance < RANGE - 1e-3:
            room = distance - STOP_MARGIN
            stop = speed ** 2 / (2.0 * max(room, LEAST_ROOM))
            red = named["signal_red"] > 0.5
            amber = named["signal_amber"] > 0.5 and stop <= self.full_brake
            if (red and stop <= TOO_LATE * self.full_brake) or amber:
                needed = max(needed, stop)
                hold = hold or (red and room < HOLD_ZONE)
        junction = named["junction_distance"]  # [m] to the end of the ego's lane; 0 inside
        if self.give_way and named["give_way"] > 0.5 and 0 < junction < RANGE - 1e-3:
            room = junction - STOP_MARGIN
            stop = speed ** 2 / (2.0 * max(room, LEAST_ROOM))
            if stop <= TOO_LATE * self.full_brake:
                needed = max(needed, stop)
                hold = hold or room < HOLD_ZONE
        return needed, hold

    def limit(self, observation: np.ndarray, action: np.ndarray) -> np.ndarray:
        """``action`` [steer, throttle], its throttle lowered when the shield brakes."""
        needed, hold = self.needed(observation)
        if needed <= TRIGGER and not hold:
            return action
        brake = max(min(needed / self.full_brake, 1.0) if needed > TRIGGER else 0.0,
                    HOLD if hold else 0.0)
        limited = np.array(action, copy=True)
        limited[1] = min(float(action[1]), -brake)
        return limited


def shielded(policy: Callable[[np.ndarray], np.ndarray], shield: BrakeShield
             ) -> Callable[[np.ndarray], np.ndarray]:
    """``policy`` (one observation -> one action) with ``shield`` on its throttle."""

    def act(observation: np.ndarray) -> np.ndarray:
        return shield.limit(observation, policy(observation))

    return act
