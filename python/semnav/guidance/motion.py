"""The wearer's motion from the pose stream: standing still, walking, turning.

Speed and turn rate are measured over a window (half a second by default) rather than from
frame to frame, so tracking jitter of a few millimetres per frame does not read as walking.
Standing still is the paper's trigger for announcing what is around: it needs calm (speed and
turn rate below thresholds) held for a while, so a pause of a step does not read as standing.
Anything not calm is walking (or turning on the spot): a slow walk still gets warnings.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from semnav.wearer import WearerFrame

UNKNOWN, STILL, WALKING, TURNING = "unknown", "still", "walking", "turning"


@dataclass(frozen=True)
class MotionSettings:
    window_s: float = 0.5
    still_speed: float = 0.12  # m/s, below this (and still_turn) is calm
    still_turn_deg_s: float = 12.0
    still_hold_s: float = 1.0  # calm this long is standing still
    walk_speed: float = 0.3  # m/s, above this is walking
    turn_deg_s: float = 30.0  # turning on the spot above this (when not walking)


@dataclass(frozen=True)
class Motion:
    state: str
    speed: float  # m/s along the floor
    forward_speed: float  # m/s along the body's heading (negative: stepping back)
    turn_deg_s: float  # positive: turning right
    since: float  # timestamp the state began


class MotionTracker:
    def __init__(self, settings: MotionSettings | None = None) -> None:
        self.settings = settings or MotionSettings()
        self._history: deque[tuple[float, np.ndarray, float]] = deque()  # t, position, yaw
        self._state = UNKNOWN
        self._since = 0.0
        self._calm_since: float | None = None

    def update(self, t: float, wearer: WearerFrame | None) -> Motion:
        """The motion at time t; `wearer` None means tracking is lost (state unknown)."""
        s = self.settings
        if wearer is None:
            self._history.clear()
            self._calm_since = None
            return self._set(UNKNOWN, t, 0.0, 0.0, 0.0)
        yaw = wearer.yaw()
        if self._history:
            previous = self._history[-1][2]
            yaw = previous + (yaw - previous + np.pi) % (2 * np.pi) - np.pi  # unwrapped
        self._history.append((t, wearer.origin.copy(), yaw))
        while len(self._history) > 2 and t - self._history[1][0] >= s.window_s:
            self._history.popleft()
        t0, p0, yaw0 = self._history[0]
        span = t - t0
        if span < 0.5 * s.window_s:
            return self._set(self._state, t, 0.0, 0.0, 0.0)
        step = wearer.origin - p0
        step -= wearer.up * (wearer.up @ step)
        speed = float(np.linalg.norm(step)) / span
        forward_speed = float(step @ wearer.forward) / span
        # Yaw grows counter-clockwise about up; a right turn is positive here.
        turn = -float(np.degrees(yaw - yaw0)) / span
        calm = speed < s.still_speed and abs(turn) < s.still_turn_deg_s
        if calm:
            self._calm_since = t if self._calm_since is None else self._calm_since
            state = STILL if t - self._calm_since >= s.still_hold_s else self._state
        else:
            self._calm_since = None
            if speed >= s.walk_speed:
                state = WALKING
            elif abs(turn) >= s.turn_deg_s:
                state = TURNING
            else:  # moving slowly, not calm: warnings on (a slow walk after standing too)
                state = WALKING
        return self._set(state, t, speed, forward_speed, turn)

    def _set(self, state: str, t: float, speed: float, forward: float, turn: float) -> Motion:
        if state != self._state:
            self._state, self._since = state, t
        return Motion(state, speed, forward, turn, self._since)
