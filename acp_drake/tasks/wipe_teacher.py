"""The scripted teacher of vase wiping: one hand holds the vase, the other wipes the mark.

Both know the scene (privileged): the vase's pose from the plant and the mark's remaining
cells from the MarkCleaner. Like a person's hand, each is stiff in free space and soft along
the contact normal, where it pushes with a chosen force.
"""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np

from acp_drake.control.hand import HandTarget, reach
from acp_drake.control.wrench import STANDARD_GRAVITY_W
from acp_drake.tasks.vase import MarkGrid, VaseShape, is_clean_enough, mark_bounding_box

STANDOFF = 0.06  # pre-contact distance from the surface [m]
APPROACH_LEAD = 0.005  # [m]
TOUCH_LEAD, TOUCH_SLOW_ZONE = 0.002, 0.02  # the lead within this distance of the surface [m]
# The hand acts through the admittance input one tick late: its damping D must stay well
# below M / (2 ms) (0.1 kg virtual mass: 50 N s/m) or the delayed feedback rings.
FREE_STIFFNESS, FREE_DAMPING = 400.0, 8.0
NORMAL_STIFFNESS = 40.0  # the hand is soft along the contact normal [N/m]
SPONGE_HALF_LENGTH = 0.035  # the sponge's long side runs up the vase [m]
SPONGE_HALF_WIDTH = 0.025
STROKE_LEAD = 0.012  # how far the hand leads the sponge along a stroke [m]
# The UR5e's wrist (wrist_2/3 links, about 4.5 cm in radius) sits this far behind the TCP on the
# tool axis: a tool pointing up into a low surface puts the wrist into the table [m].
WRIST_BEHIND_TCP = 0.24
WRIST_CLEARANCE = 0.065  # the wrist axis' least height above the table [m]
# A stroke ends where the surface turns more than this from facing the wiping arm: beyond it the
# arm stretches towards its elbow singularity (a vase turning under the sponge drags it there).
MAX_FACING_ANGLE = math.radians(70.0)
CLEAN_HALF_BAND = 0.022  # half the height a stroke reliably cleans (the sponge's pressed middle)
# A hand wiping a tall, narrow-footed vase presses gently: the push times the mark's height
# stays below this share of the weight times the foot's radius (the moment that keeps the vase
# standing), and at least MIN_PRESS_FORCE [N]. Seen in collection: the drawn push tipped vases
# over where it exceeded about 0.6 of that moment.
TIP_MARGIN, MIN_PRESS_FORCE = 0.5, 2.0
GRAVITY = float(-STANDARD_GRAVITY_W[2])  # [m/s^2]


def mark_height(shape: VaseShape, mark: MarkGrid) -> float:
    """The dirty cells' area-weighted height [m, vase frame] (mid height if clean)."""
    area = (mark.dirty * mark.area).sum(axis=1)
    return float(area @ mark.z / area.sum()) if area.sum() > 0.0 else 0.5 * shape.height


def tipping_ratio(push: float, shape: VaseShape, mark: MarkGrid, mass: float,
                  foot_radius: float) -> float:
    """A push at the mark's height: its moment about the foot's edge over the weight's."""
    return push * max(mark_height(shape, mark), 1e-3) / (mass * GRAVITY * foot_radius)


def untipping_press_force(drawn: float, shape: VaseShape, mark: MarkGrid, mass: float,
                          foot_radius: float) -> float:
    """The drawn pressing force [N], eased off where its tipping ratio would exceed TIP_MARGIN
    (never below MIN_PRESS_FORCE)."""
    cap = TIP_MARGIN * mass * GRAVITY * foot_radius / max(mark_height(shape, mark), 1e-3)
    return float(min(drawn, max(cap, MIN_PRESS_FORCE)))


def max_up_tilt(height: float) -> float:
    """The largest upward tilt of the tool axis [rad] that keeps the wrist above the table with
    the TCP at `height`."""
    return math.asin(float(np.clip((height - WRIST_CLEARANCE) / WRIST_BEHIND_TCP, 0.0, 1.0)))


def tool_rotation_facing(normal_W: np.ndarray, up_W: np.ndarray,
                         up_tilt_limit: float = 0.0) -> np.ndarray:
    """Tool rotation with z into the surface (-normal) and x along `up` (the sponge's long side
    up the vase); the tool axis points at most `up_tilt_limit` above horizontal (wrist
    clearance, see max_up_tilt)."""
    z = -normal_W / np.linalg.norm(normal_W)
    if z[2] > math.sin(up_tilt_limit):
        z = _horizontal(z) * math.cos(up_tilt_limit) + np.array([0.0, 0.0,
                                                                  math.sin(up_tilt_limit)])
    x = up_W - (up_W @ z) * z
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def short_stroke_end(start: float, dirty_lo: float, dirty_hi: float, reach: float,
                     radius: float) -> float:
    """The vase angle where a stroke from `start` (below dirty_lo) stops so that its sponge's
    leading edge, with the hand's lead, ends `reach` of the way across [dirty_lo, dirty_hi];
    never within 1 cm of arc from the start."""
    edge = dirty_lo + reach * (dirty_hi - dirty_lo)
    return max(edge - (SPONGE_HALF_WIDTH + STROKE_LEAD) / radius, start + 0.01 / radius)


@dc.dataclass
class VaseSurface:
    """The vase's surface in world, from its shape and current pose."""

    shape: VaseShape
    vase_body_index: int

    def frame(self, body_poses, theta: float, z: float) -> tuple[np.ndarray, np.ndarray,
                                                                  np.ndarray]:
        """(point, outward normal, up tangent) in world at (theta, z) of the vase."""
        X_WV = body_poses[self.vase_body_index]
        R = X_WV.rotation().matrix()
        p = self.shape.point(theta, z)
        n = self.shape.normal(theta, z)
        up = np.cross(n, np.array([-math.sin(theta), math.cos(theta), 0.0]))
        return X_WV.translation() + R @ p, R @ n, R @ up

    def theta_of(self, body_poses, p_W: np.ndarray, near: float = 0.0) -> float:
        """The vase angle (about its axis) of a world point, unwrapped to within pi of
        `near`."""
        p_V = body_poses[self.vase_body_index].inverse() @ p_W
        theta = math.atan2(p_V[1], p_V[0])
        return near + math.remainder(theta - near, 2.0 * math.pi)

    def height_of(self, body_poses, p_W: np.ndarray) -> float:
        """The height of a world point in the vase frame, clipped to the vase."""
        p_V = body_poses[self.vase_body_index].inverse() @ p_W
        return float(np.clip(p_V[2], 0.0, self.shape.height))


def _horizontal(v: np.ndarray) -> np.ndarray:
    """The unit horizontal part of a vector (the vase's outward radial direction)."""
    h = np.array([v[0], v[1], 0.0])
    return h / max(float(np.linalg.norm(h)), 1e-9)


def _approach(p_tool: np.ndarray, goal: np.ndarray, lead: float = APPROACH_LEAD) -> np.ndarray:
    """A point at most `lead` ahead of the tool on the way to `goal`: with the arm's damping
    in teaching mode, a calm reach (about 0.1-0.2 m/s at APPROACH_LEAD)."""
    return reach(p_tool, goal, lead)[0]


class HoldPlan:
    """The holding hand: approach the vase's side at mid height, then hold the sponge there
    firmly (a stiff hand at a spot just inside the surface where the vase first stood, plus a
    light push), so that the vase is clamped between the two sponges.

    From the standoff, a `calm` hand moves in (its target `lead` ahead, TOUCH_LEAD within
    `slow_zone` of the surface) until the sponge touches, and only then holds; otherwise the
    hold spring is set at once and pulls the hand across the gap. A hand that `grips` holds
    at once where it feels the vase while still approaching (a teacher taking over a hand
    already on the vase, acp_drake.dataset.wipe_takeover).
    """

    # phase (approach, touch, press), the hold point in world (3), when contact was last felt
    state_size = 5
    APPROACH, TOUCH, PRESS = 0, 1, 2
    HOLD_STIFFNESS = 600.0  # [N/m], along the normal too
    HOLD_DEPTH = 0.003  # the hold point lies this far inside the surface [m]
    REGRIP_TIME = 0.3  # no contact for this long [s]: hold again where the vase is now
    TOUCH_TIMEOUT = 3.0  # a touch that feels nothing for this long holds anyway [s]

    def __init__(self, surface: VaseSurface, theta: float, z: float, force: float,
                 on_force: float, calm: bool = False, lead: float = APPROACH_LEAD,
                 slow_zone: float = TOUCH_SLOW_ZONE, grips: bool = False) -> None:
        self._surface, self._theta, self._z = surface, theta, z
        self._force, self._on, self._calm = force, on_force, calm
        self._lead, self._slow_zone, self._grips = lead, slow_zone, grips

    def initial_state(self) -> np.ndarray:
        return np.zeros(self.state_size)

    def step(self, state: np.ndarray, obs) -> tuple[np.ndarray, HandTarget]:
        p, n, up = self._surface.frame(obs.body_poses, self._theta, self._z)
        R = tool_rotation_facing(n, up)
        p_tool = obs.X_WT.translation()
        hold_here = p - self.HOLD_DEPTH * n  # a hold point where the vase stands now
        touching = float(np.linalg.norm(obs.contact_force_W)) > self._on
        if state[0] == self.APPROACH and self._grips and touching:
            state[0], state[4] = self.PRESS, obs.time
            state[1:4] = hold_here
        if state[0] == self.APPROACH:
            pre = p + STANDOFF * n
            if np.linalg.norm(p_tool - pre) < 0.01:
                state[0], state[4] = self.TOUCH, obs.time
                if not self._calm:  # hold at once: the spring pulls the hand in
                    state[0] = self.PRESS
                    state[1:4] = hold_here
            return state, HandTarget(position=_approach(p_tool, pre), rotation=R,
                                     stiffness=FREE_STIFFNESS, damping=FREE_DAMPING)
        if state[0] == self.TOUCH:
            # In with the target `lead` ahead, TOUCH_LEAD over the last slow_zone, like the wiping
            # hand's touch (the spring set at the hold point from the standoff pulls the hand
            # 7 cm at about 1 m/s into the vase: 17 N at first contact).
            if touching or obs.time - state[4] > self.TOUCH_TIMEOUT:
                state[0], state[4] = self.PRESS, obs.time
                state[1:4] = hold_here
            else:
                near = (p_tool - p) @ n < self._slow_zone
                return state, HandTarget(
                    position=_approach(p_tool, hold_here, TOUCH_LEAD if near else self._lead),
                    rotation=R, normal=-n, normal_force=1.0, stiffness=FREE_STIFFNESS,
                    stiffness_normal=NORMAL_STIFFNESS * 4, damping=FREE_DAMPING)
        # The hold point itself, not a capped reach towards it: the hand resists the vase
        # being dragged away by the wiping arm with a force that grows with the drift. A vase
        # knocked out of the hand (no contact for REGRIP_TIME) is held again where it stands.
        if touching:
            state[4] = obs.time
        elif obs.time - state[4] > self.REGRIP_TIME:
            state[1:4] = hold_here
            state[4] = obs.time
        hold = state[1:4]
        return state, HandTarget(position=hold.copy(), rotation=R, normal=-n,
                                 normal_force=self._force, stiffness=self.HOLD_STIFFNESS,
                                 stiffness_normal=self.HOLD_STIFFNESS, damping=FREE_DAMPING)


class WipePlan:
    """The wiping hand: strokes across the remaining mark until it is clean.

    Per stroke: approach a point STANDOFF off the surface at the stroke's start, move in until
    the sponge touches, slide along the vase's circumference across the mark while pushing with
    `force` along the normal, then lift off. Strokes are planned from the remaining mark's cells
    (privileged knowledge), alternating direction, at most `max_strokes`. A `first_stroke_reach`
    below 1 stops the first stroke part-way: its sponge covers that share of the dirty cells'
    arc, and the next stroke comes back for the rest (a recovery demonstration). A
    `return_offset` above 0 wipes back and forth: each stroke runs `return_offset` / 2 below
    the planned height and, without lifting, comes back as far above it (one wipe, a band
    `return_offset` taller).
    """

    # state: phase, stroke count, phase start time, stroke theta from, to, z, current theta,
    # the return stroke's height (NaN: none)
    state_size = 8
    WAIT, APPROACH, TOUCH, STROKE, LIFT, DONE, RETURN = range(7)
    LIFT_TIME = 1.5  # [s]
    RETURN_TURN_SHARE = 0.3  # the return stroke reaches its height this share of the way back
    RETURN_SLACK = 1.0  # [s] added to twice a return's time at the stroke speed: its time limit

    def __init__(self, surface: VaseSurface, mark: MarkGrid, *, force: float, speed: float,
                 max_strokes: int, start_time: float, on_force: float, off_force: float,
                 home: np.ndarray, first_stroke_reach: float = 1.0,
                 return_offset: float = 0.0) -> None:
        self._surface, self._mark = surface, mark
        self._force, self._speed = force, speed
        self._max_strokes, self._start = max_strokes, start_time
        self._on, self._off = on_force, off_force
        self._home = np.asarray(home, dtype=float)
        self._first_reach = float(first_stroke_reach)
        self._return_offset = float(return_offset)

    def return_time_limit(self, length: float) -> float:
        """How long [s] a return stroke `length` [m] long may take before it lifts off: without a
        limit, a sponge that sticks on the way back would press there until the episode ends."""
        return 2.0 * length / self._speed + self.RETURN_SLACK

    def initial_state(self) -> np.ndarray:
        return np.array([self.WAIT, 0, 0, 0, 0, 0, 0, np.nan], dtype=float)

    def _facing_theta(self, body_poses, near: float) -> float:
        """The vase angle whose surface faces the wiping arm (towards its home pose)."""
        p_V = body_poses[self._surface.vase_body_index].translation()
        return self._surface.theta_of(body_poses, p_V + _horizontal(self._home - p_V), near)

    def _plan_stroke(self, state: np.ndarray, obs) -> bool:
        """Sets the next stroke in `state` from the remaining cells; False when done.

        The stroke's height is the one whose cleaned band covers the most remaining area (so
        later strokes go for the rims an earlier one left), its span the dirty cells' within
        that band plus a margin, kept within MAX_FACING_ANGLE of facing the arm."""
        grid = self._mark
        grid_now = dc.replace(grid, dirty=obs.task_info.reshape(grid.dirty.shape) > 0.5)
        if (mark_bounding_box(grid_now) is None or is_clean_enough(grid_now)
                or state[1] >= self._max_strokes):
            return False
        row_area = (grid_now.dirty * grid.area).sum(axis=1)
        covered = np.array([row_area[np.abs(grid.z - z) <= CLEAN_HALF_BAND].sum()
                            for z in grid.z])
        best = np.flatnonzero(covered >= covered.max() - 1e-12)
        last = best[0]
        while last + 1 in best:  # the middle of the first run of best heights
            last += 1
        z = 0.5 * (grid.z[best[0]] + grid.z[last])
        cols = np.flatnonzero(grid_now.dirty[np.abs(grid.z - z) <= CLEAN_HALF_BAND].any(axis=0))
        r = float(self._surface.shape.radius(z))
        margin = (SPONGE_HALF_WIDTH + 0.01) / r
        dirty_arc = (grid.theta0 + cols.min() * grid.dtheta,
                     grid.theta0 + (cols.max() + 1) * grid.dtheta)
        lo, hi = dirty_arc[0] - margin, dirty_arc[1] + margin
        facing = self._facing_theta(obs.body_poses, 0.5 * (lo + hi))
        lo, hi = max(lo, facing - MAX_FACING_ANGLE), min(hi, facing + MAX_FACING_ANGLE)
        if hi - lo < 2.0 * margin:  # the mark has turned away out of reach
            return False
        if state[1] == 0 and self._first_reach < 1.0:
            hi = min(hi, short_stroke_end(lo, *dirty_arc, self._first_reach, r))
        # Back and forth ends where it began: every stroke then starts on the same side.
        reverse = state[1] % 2 == 1 and self._return_offset == 0.0
        span = (hi, lo) if reverse else (lo, hi)
        z_return = np.nan
        if self._return_offset > 0.0:
            z_lo, z_hi = float(grid.z.min()), float(grid.z.max())
            z, z_return = (float(np.clip(z - 0.5 * self._return_offset, z_lo, z_hi)),
                           float(np.clip(z + 0.5 * self._return_offset, z_lo, z_hi)))
        state[3], state[4], state[5], state[6], state[7] = span[0], span[1], z, span[0], z_return
        return True

    def step(self, state: np.ndarray, obs) -> tuple[np.ndarray, HandTarget]:
        t, phase = obs.time, int(state[0])
        p_tool = obs.X_WT.translation()
        R_tool = obs.X_WT.rotation().matrix()
        force = float(np.linalg.norm(obs.contact_force_W))
        if phase == self.WAIT:
            if t >= self._start:
                state[0] = self.APPROACH if self._plan_stroke(state, obs) \
                    else self.DONE
                state[2] = t
            return state, HandTarget(position=self._home, rotation=R_tool,
                                     stiffness=FREE_STIFFNESS, damping=FREE_DAMPING)
        if phase == self.DONE:  # a calm reach home (a spring at home would swing the arm back)
            return state, HandTarget(position=_approach(p_tool, self._home), rotation=R_tool,
                                     stiffness=FREE_STIFFNESS, damping=FREE_DAMPING)
        theta, z = state[6], state[5]
        p, n, up = self._surface.frame(obs.body_poses, theta, z)
        R = tool_rotation_facing(n, up, max_up_tilt(p[2]))
        if phase == self.APPROACH:
            # Go round the vase at the standoff distance (never through it): step from the
            # tool's own angle and height towards the stroke's start, then in.
            theta_tool = self._surface.theta_of(obs.body_poses, p_tool, near=theta)
            z_tool = self._surface.height_of(obs.body_poses, p_tool)
            theta_next = theta_tool + float(np.clip(theta - theta_tool, -0.12, 0.12))
            z_next = z_tool + float(np.clip(z - z_tool, -0.015, 0.015))
            q, m, u = self._surface.frame(obs.body_poses, theta_next, z_next)
            # Stand off horizontally (along the normal, a tilted profile would make the path's
            # height depend on the standoff and the reach could stall short of the start).
            goal = q + STANDOFF * _horizontal(m)
            if np.linalg.norm(p_tool - (p + STANDOFF * _horizontal(n))) < 0.012:
                state[0], state[2] = self.TOUCH, t
            return state, HandTarget(position=_approach(p_tool, goal),
                                     rotation=tool_rotation_facing(m, u, max_up_tilt(goal[2])),
                                     stiffness=FREE_STIFFNESS, damping=FREE_DAMPING)
        if phase == self.TOUCH:
            if force > self._on or t - state[2] > 3.0:
                state[0], state[2] = self.STROKE, t
            # The last TOUCH_SLOW_ZONE to the surface at a smaller lead: a slower first contact
            # (its impact on the soft sponge came near the 30 N limit on some vase meshes).
            goal = p - 0.005 * n
            near = (p_tool - p) @ n < TOUCH_SLOW_ZONE
            return state, HandTarget(position=_approach(p_tool, goal,
                                                        TOUCH_LEAD if near else APPROACH_LEAD),
                                     rotation=R,
                                     normal=-n, normal_force=1.0, stiffness=FREE_STIFFNESS,
                                     stiffness_normal=NORMAL_STIFFNESS * 4, damping=FREE_DAMPING)
        if phase in (self.STROKE, self.RETURN):
            # The hand leads the sponge by a little along the stroke (a person drags the tool;
            # a target running ahead on a clock would wind up the hand's spring when the
            # sponge sticks).
            r = float(self._surface.shape.radius(z))
            direction = math.copysign(1.0, state[4] - state[3])
            theta_tool = self._surface.theta_of(obs.body_poses, p_tool, near=theta)
            state[6] = theta_tool + direction * STROKE_LEAD / r
            if phase == self.RETURN:  # up (or down) to the return's height early in the way back
                arc = state[4] - state[3]
                done = (theta_tool - state[3]) / arc if abs(arc) > 1e-9 else 1.0
                z = state[5] + (state[7] - state[5]) * float(
                    np.clip(done / self.RETURN_TURN_SHARE, 0.0, 1.0))
            beyond = direction * (theta_tool - state[4]) >= 0.0
            if phase == self.STROKE:  # a return runs back towards the arm: within reach
                facing = self._facing_theta(obs.body_poses, theta_tool)
                beyond = beyond or abs(theta_tool - facing) > MAX_FACING_ANGLE
            else:  # a sponge stuck on the way back (an arm stretched far round) gives up
                beyond = beyond or t - state[2] > self.return_time_limit(abs(arc) * r)
            if beyond:
                if phase == self.STROKE and not math.isnan(state[7]):
                    # Turn without lifting: back to where the stroke began.
                    state[0], state[2] = self.RETURN, t
                    state[3], state[4] = theta_tool, state[3]
                else:
                    state[0], state[2] = self.LIFT, t
                    if phase == self.RETURN:
                        state[5], state[7] = state[7], np.nan
            p, n, up = self._surface.frame(obs.body_poses, state[6], z)
            R = tool_rotation_facing(n, up, max_up_tilt(p[2]))
            tangent = np.cross(up, n) * direction
            return state, HandTarget(position=p, rotation=R, velocity=self._speed * tangent,
                                     normal=-n, normal_force=self._force,
                                     stiffness=FREE_STIFFNESS, stiffness_normal=NORMAL_STIFFNESS,
                                     damping=FREE_DAMPING)
        # LIFT: back off (horizontally, keeping the wrist up) until the sponge is free, then plan
        # the next stroke; an arm that cannot quite reach the standoff point (stretched far
        # round the vase) moves on after LIFT_TIME.
        pre = p + STANDOFF * _horizontal(n)
        if force < self._off and (np.linalg.norm(p_tool - pre) < 0.015
                                  or t - state[2] > self.LIFT_TIME):
            state[1] += 1
            state[2] = t
            state[0] = self.APPROACH if self._plan_stroke(state, obs) else self.DONE
        return state, HandTarget(position=_approach(p_tool, pre), rotation=R,
                                 stiffness=FREE_STIFFNESS, damping=FREE_DAMPING)
