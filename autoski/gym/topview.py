"""The top view ``render()`` draws (``render_view="top"``): the slope from above, downhill to the right, with the
gates' poles in their colours, the obstacles, the finish line, the track skied so far and the robot."""

from __future__ import annotations

import math

import cv2
import numpy as np
from numpy.typing import NDArray

from sim.course import Course

WIDTH_PX = 800
MARGIN_PX = 10
SNOW = (245, 248, 252)
TRACK = (40, 40, 40)
ROBOT = (20, 170, 60)
POLE = {"red": (220, 30, 30), "blue": (30, 60, 220)}
OBSTACLE = (120, 110, 100)
EDGE = (180, 190, 200)


def top_view(course: Course, track_xy: list[tuple[float, float]], heading_rad: float) -> NDArray[np.uint8]:
    """An RGB image (uint8) of ``course`` with the points ``track_xy`` (x, y in W) and the robot at the last one."""
    x0, x1 = course.start.x_m - 5.0, course.finish_x_m + 5.0
    half = course.slope.width_m / 2.0
    scale = (WIDTH_PX - 2 * MARGIN_PX) / (x1 - x0)
    height = math.ceil(2 * half * scale) + 2 * MARGIN_PX

    def px(x: float, y: float) -> tuple[int, int]:  # y to the left when facing downhill: up in the image
        return (round(MARGIN_PX + (x - x0) * scale), round(MARGIN_PX + (half - y) * scale))

    img = np.empty((height, WIDTH_PX, 3), dtype=np.uint8)
    img[:] = SNOW
    usable = course.slope.usable_half_width_m
    for y in (usable, -usable):
        cv2.line(img, px(x0, y), px(x1, y), EDGE, 1)
    cv2.line(img, px(course.finish_x_m, half), px(course.finish_x_m, -half), TRACK, 1)
    for o in course.obstacles:
        cv2.circle(img, px(o.x_m, o.y_m), max(2, round(o.radius_m * scale)), OBSTACLE, -1)
    for g in course.gates:
        colour = POLE.get(g.color, TRACK)
        for side in (1.0, -1.0):
            cv2.circle(img, px(g.x_m, g.y_m + side * g.width_m / 2.0), 2, colour, -1)
    if len(track_xy) > 1:
        pts = np.array([px(x, y) for x, y in track_xy], dtype=np.int32).reshape(-1, 1, 2)
        cv2.polylines(img, [pts], False, TRACK, 1)
    if track_xy:
        x, y = track_xy[-1]
        tip = (x + 1.5 * math.cos(heading_rad), y + 1.5 * math.sin(heading_rad))
        cv2.circle(img, px(x, y), 3, ROBOT, -1)
        cv2.line(img, px(x, y), px(*tip), ROBOT, 1)
    return img
