"""The scripted teacher of item flipping: a point finger lifts the item's far end about its
pivot edge at the fixture's wall until it stands.

The teacher knows the scene (privileged): the item's and the fixture's poses from the plant
every tick. Like a person's finger it is stiff in free space; on the item it pushes into the far
end face, near its top edge, towards the pivot edge with a chosen force (soft along that
direction) and drags the contact point up along the arc that the far top edge describes about
the pivot (stiff across), so that friction lifts the far end (pressing down or pushing at the
top cannot flip a flat item, see `acp_drake.tasks.flip_objects`).

Phases: approach (to a point just behind the far face near its top edge; the finger tip's
centre is the TCP), touch (move into the face until the sensor reads `on_force`), slide
(push_and_flip only: push the item horizontally until it touches the wall), pivot (lift along
the arc while pushing towards the pivot), hold (with a `release_rest_time`: once the item has
turned by `release_deg`, stop dragging and keep pushing until it has rested, turning less than
a degree, for that long), release (once the item has turned by `release_deg`, or after the
hold: ease the push off, then lift the finger off), retreat and done. A pivot that loses the
item (no contact, or no progress for a while) backs off and starts again from the approach,
pushing harder, as a person would (`flip.weak_first_push_share` makes a share of the first
tries too weak to tip the item, so that the demonstrations show such retries). A teacher that
takes over from a policy that lost the item (`lost_at`) starts in that back-off, then pushes as
on a first try (README "Item flipping": ACPs trained with such takeovers, with this push or a
harder one, did worse than without).
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np

from acp_drake.control.hand import HandTarget, reach
from acp_drake.tasks.flip_objects import (
    FOOT_RADIUS,
    ItemSpec,
    far_top_edge,
    item_rotation_deg,
    pivot_weight_torque,
)

FINGER_RADIUS = 0.012  # the finger's tip sphere [m] (models/tools/finger.sdf)
FINGER_MU = 0.8  # its dynamic friction
# A push above this times the item's thickness [N/m] sinks the soft tip over a thin item's edge.
THIN_FORCE_PER_M = 300.0
# The push is at least this many times what friction needs to lift the item; on a light fixture,
# which a firm push slides away, the person pushes just above what it takes.
LIFT_MARGIN, LIGHT_FIXTURE_MARGIN = 3.0, 1.6
STANDOFF = 0.02  # pre-contact gap between the finger's surface and the far face [m]
APPROACH_SPEED = 0.05  # [m/s] (a faster arm shakes the wrist sensor)
REACH_LEAD = 0.006  # the hand leads the tool by this much in free motion [m]
FREE_STIFFNESS, FREE_DAMPING = 200.0, 8.0
ACROSS_STIFFNESS = 600.0  # the hand across the push direction on the item [N/m]
PIVOT_STIFFNESS, PIVOT_DAMPING = 1500.0, 15.0  # ... while it drags the face up
ALONG_STIFFNESS = 40.0  # the hand is soft along the push direction [N/m]
CONTACT_DAMPING = 8.0
# The hand's hold on the tool's orientation. More rotational damping (0.6 N m s/rad) against the
# teaching controller's 0.001 kg m^2 makes the wrist chatter (+-20 N on the wrist sensor).
ROT_STIFFNESS, ROT_DAMPING = 3.0, 0.2
TOUCH_SPEED = 0.02  # [m/s]
TOUCH_FELT, TOUCH_FORCE = 0.25, 1.5  # once the face is felt [N], the hand leans in [N]
TOUCH_LEAD, TOUCH_STIFFNESS = 0.002, 100.0  # the hand leads the finger into the face [m]
RAMP_TIME = 0.5  # the pivot's push ramps up over this time [s]
EASE_OFF_TIME = 0.3  # release: the push eases off over this time before the finger lifts [s]
WALL_CONTACT_GAP = 0.0015  # slide phase: the item touches the wall below this gap [m]
LOST_FORCE = 0.3  # pivot: below this sensor force the finger has lost the item [N]
LOST_TIME = 0.4  # ... for this long [s]
NO_PROGRESS_TIME = 1.5  # pivot: no rotation progress for this long: start again [s]
MAX_RETRIES = 3
# Each retry pushes this fraction of the first push harder: after MAX_RETRIES, 1.9x a first
# push that THIN_FORCE_PER_M keeps within 12 N (the thickest items, 40 mm), i.e. below 23 N.
RETRY_PUSH_GAIN = 0.3
EDGE_CLEARANCE = 0.0015  # the finger's centre stays this far below the far top edge [m]
HOLD_FALLBACK_DEG = 5.0  # hold: an item that falls back this far below release_deg is lifted again


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _approach(p_tool: np.ndarray, goal: np.ndarray, speed: float = APPROACH_SPEED
              ) -> tuple[np.ndarray, np.ndarray]:
    """(position, velocity) of a hand moving the tool towards goal at `speed`, slowing down
    over the last 2 cm."""
    return reach(p_tool, goal, REACH_LEAD, speed)


@dc.dataclass(frozen=True)
class FlipGeometry:
    """Where the finger works on one item, in the item frame I (see flip_objects)."""

    contact: np.ndarray  # the contact point on the far face, near its top edge
    pivot: np.ndarray  # a point on the edge the item turns about
    top: float  # the height of the far top edge

    @classmethod
    def of(cls, item: ItemSpec, offset: float) -> FlipGeometry:
        """The finger touches the far face at its middle height (`offset` [m] up or down, a
        person's variation), but with its sphere clear of the table."""
        edge = far_top_edge(item)
        top = edge[2]
        z = min(max(FOOT_RADIUS + item.thickness / 2.0 + offset, FINGER_RADIUS + 0.0015),
                top - 0.0015)
        contact = np.array([edge[0], 0.0, z])
        # A prism turns about its thin edge at the wall, a box or cylinder about its top +x edge.
        pivot = np.zeros(3) if item.kind == "prism" else np.array([-FOOT_RADIUS, 0.0, top])
        return cls(contact=contact, pivot=pivot, top=float(top))


@dc.dataclass(frozen=True)
class FlipStyle:
    """One episode's teacher (a person's variation), drawn from the scenario's rng."""

    pivot_force: float  # push into the face towards the pivot [N]
    pivot_speed: float  # the finger's speed along the arc [m/s]
    slide_force: float  # push_and_flip: horizontal push to the wall [N]
    offset: float  # contact height from the far face's middle [m]
    # The first try pushes this times pivot_force (flip.weak_first_push_share; retries push
    # as usual): below 1, a first press too weak to tip the item.
    first_push_scale: float = 1.0


class FlipPlan:
    """The flipping finger (a HandPlan: pure `step(state, obs) -> (state, HandTarget)`).

    state: phase, phase start time, retries, best rotation [deg], time of the best rotation,
    time since contact was last felt, a stored point (3) for release and retreat.
    """

    state_size = 9
    APPROACH, TOUCH, SLIDE, PIVOT, RELEASE, RETREAT, BACK_OFF, DONE, HOLD = range(9)
    PHASE, T0, RETRIES, BEST, T_BEST, T_FELT, POINT = 0, 1, 2, 3, 4, 5, slice(6, 9)

    def __init__(self, item: ItemSpec, style: FlipStyle, *, item_body_index: int,
                 fixture_body_index: int, R_WI0: np.ndarray, p_WI0: np.ndarray,
                 slide_first: bool, release_deg: float, on_force: float,
                 tool_rotation: np.ndarray, release_rest_time: float = 0.0,
                 lost_at: np.ndarray | None = None) -> None:
        self._item = item
        self._style = style
        self._geometry = FlipGeometry.of(item, style.offset)
        self._item_index = int(item_body_index)
        self._fixture_index = int(fixture_body_index)
        self._R0 = np.asarray(R_WI0, dtype=float)
        self._p0 = np.asarray(p_WI0, dtype=float)
        self._slide_first = slide_first
        self._release_deg = release_deg
        self._release_rest_time = release_rest_time
        self._on = on_force
        self._R_tool = np.asarray(tool_rotation, dtype=float)
        self._mu = finger_friction(item)
        self._lost_at = None if lost_at is None else np.asarray(lost_at, dtype=float)

    def _push_and_lead(self, retries: float) -> tuple[float, float]:
        """The push into the face [N] (a person pushes harder after each failed try) and the
        hand's lead up the face [m] for a drag that lifts the item within what friction holds."""
        push = self._style.pivot_force * (1.0 + RETRY_PUSH_GAIN * retries)
        if retries == 0:
            push *= self._style.first_push_scale
        drag = min(0.8 * self._mu * push, max(4.0 * lift_force(self._item), 2.0))
        return push, drag / PIVOT_STIFFNESS

    def initial_state(self) -> np.ndarray:
        state = np.zeros(self.state_size)
        state[self.PHASE] = self.APPROACH
        if self._lost_at is not None:  # taking over where a policy lost the item: back off
            state[self.PHASE] = self.BACK_OFF
            state[self.POINT] = self._lost_at
        return state

    def _free(self, motion: tuple[np.ndarray, np.ndarray]) -> HandTarget:
        position, velocity = motion
        return HandTarget(position=position, rotation=self._R_tool, velocity=velocity,
                          stiffness=FREE_STIFFNESS, stiffness_normal=FREE_STIFFNESS,
                          damping=FREE_DAMPING)

    def _goto(self, state: np.ndarray, phase: int, t: float) -> None:
        state[self.PHASE], state[self.T0] = phase, t

    def _note_progress(self, state: np.ndarray, rotation: float, t: float) -> None:
        """Each degree gained moves the best rotation on and restarts the no-progress clock."""
        if rotation > state[self.BEST] + 1.0:
            state[self.BEST], state[self.T_BEST] = rotation, t

    def step(self, state: np.ndarray, obs) -> tuple[np.ndarray, HandTarget]:
        state, target = self._step(state, obs)
        target.rotational_stiffness = ROT_STIFFNESS
        target.rotational_damping = ROT_DAMPING
        return state, target

    def _step(self, state: np.ndarray, obs) -> tuple[np.ndarray, HandTarget]:
        t = obs.time
        phase = int(state[self.PHASE])
        p_tool = obs.X_WT.translation()
        force = float(np.linalg.norm(obs.contact_force_W))
        X_WI = obs.body_poses[self._item_index]
        R = X_WI.rotation().matrix()
        x_I = R[:, 0]
        x_h = _unit(np.array([x_I[0], x_I[1], 0.0]) if abs(x_I[2]) < 0.99 else self._R0[:, 0])
        geometry = self._geometry
        p_face = X_WI @ geometry.contact
        p_pivot = X_WI @ geometry.pivot
        on_face = p_face - (FINGER_RADIUS - 0.001) * x_I  # the TCP touching the far face
        rotation = item_rotation_deg(self._R0, R)
        style = self._style

        if phase == self.APPROACH:
            pre = on_face - STANDOFF * x_h
            goal = pre + np.array([0.0, 0.0, 0.03]) if p_tool[2] > pre[2] + 0.035 and \
                np.linalg.norm((p_tool - pre)[:2]) > 0.01 else pre
            if np.linalg.norm(p_tool - pre) < 0.005:
                self._goto(state, self.TOUCH, t)
            return state, self._free(_approach(p_tool, goal))

        if phase == self.TOUCH:  # creep into the face: a hard touch trips the force limit
            if force > self._on or t - state[self.T0] > 3.0:
                gap = self._wall_gap(obs.body_poses)
                self._goto(state, self.SLIDE if self._slide_first and gap > WALL_CONTACT_GAP
                           else self.PIVOT, t)
                state[self.BEST], state[self.T_BEST], state[self.T_FELT] = rotation, t, t
            across = on_face - ((on_face - p_tool) @ x_I) * x_I
            push = TOUCH_FORCE if force > TOUCH_FELT else 0.0  # lean in once it is felt
            return state, HandTarget(position=across + TOUCH_LEAD * x_I, rotation=self._R_tool,
                                     velocity=TOUCH_SPEED * x_I, stiffness=ACROSS_STIFFNESS,
                                     stiffness_normal=TOUCH_STIFFNESS, normal=x_I,
                                     normal_force=push, damping=CONTACT_DAMPING)

        if phase == self.SLIDE:
            if self._wall_gap(obs.body_poses) < WALL_CONTACT_GAP or t - state[self.T0] > 4.0:
                self._goto(state, self.PIVOT, t)
                state[self.BEST], state[self.T_BEST], state[self.T_FELT] = rotation, t, t
            return state, HandTarget(position=on_face, rotation=self._R_tool, normal=x_h,
                                     normal_force=style.slide_force * min(
                                         1.0, (t - state[self.T0]) / RAMP_TIME),
                                     stiffness=ACROSS_STIFFNESS,
                                     stiffness_normal=ALONG_STIFFNESS, damping=CONTACT_DAMPING)

        if phase == self.PIVOT:
            self._note_progress(state, rotation, t)
            if force > LOST_FORCE:
                state[self.T_FELT] = t
            if rotation >= self._release_deg:
                self._goto(state, self.HOLD if self._release_rest_time > 0.0 else self.RELEASE, t)
                state[self.T_BEST] = t
                state[self.POINT] = p_tool
            elif (t - state[self.T_FELT] > LOST_TIME or t - state[self.T_BEST] > NO_PROGRESS_TIME) \
                    and state[self.RETRIES] < MAX_RETRIES:
                state[self.RETRIES] += 1
                self._goto(state, self.BACK_OFF, t)
                state[self.POINT] = p_tool
            n = _unit(p_pivot - p_face)
            ramp = min(1.0, (t - state[self.T0]) / RAMP_TIME)
            tangent = _unit(np.cross(R[:, 1], p_face - p_pivot))
            # The hand leads the finger up the face by a fixed step (a steady drag) that grows
            # with the push, so that the finger does not slide up the face before the push
            # gives it friction; never past EDGE_CLEARANCE below the top edge, where a finger
            # going over the edge would push the item down.
            s_tool = (p_tool - on_face) @ tangent
            push, lead = self._push_and_lead(state[self.RETRIES])
            s_max = max(geometry.top - EDGE_CLEARANCE - geometry.contact[2], lead)
            across = on_face + min(s_tool + ramp * lead, s_max) * tangent
            if self._item.kind == "cylinder":
                # A lying cylinder turns on one rim point and tips sideways easily; a finger
                # that followed the tip would push it further over, so it keeps to the plane
                # the item started in.
                y0 = self._R0[:, 1]
                across = across - ((across - self._p0) @ y0) * y0
            return state, HandTarget(position=across,
                                     rotation=self._R_tool,
                                     velocity=ramp * style.pivot_speed * tangent, normal=n,
                                     normal_force=push * ramp,
                                     stiffness=PIVOT_STIFFNESS,
                                     stiffness_normal=ALONG_STIFFNESS, damping=PIVOT_DAMPING)

        if phase == self.HOLD:
            # Past the release angle the finger stops dragging (a drag would carry a wedge on
            # over the wall) and holds its push until the item has come to rest against the
            # wall (less than a degree gained for release_rest_time); one that falls back well
            # below the release angle is lifted again.
            self._note_progress(state, rotation, t)
            if rotation < self._release_deg - HOLD_FALLBACK_DEG:
                self._goto(state, self.PIVOT, t)
                state[self.BEST], state[self.T_BEST], state[self.T_FELT] = rotation, t, t
            elif t - state[self.T_BEST] >= self._release_rest_time:
                self._goto(state, self.RELEASE, t)
                state[self.POINT] = p_tool
            return state, HandTarget(position=state[self.POINT].copy(), rotation=self._R_tool,
                                     normal=_unit(p_pivot - p_face),
                                     normal_force=self._push_and_lead(state[self.RETRIES])[0],
                                     stiffness=PIVOT_STIFFNESS, stiffness_normal=ALONG_STIFFNESS,
                                     damping=PIVOT_DAMPING)

        if phase == self.BACK_OFF:  # lost the item: up and back, then approach again
            goal = state[self.POINT] + np.array([0.0, 0.0, 0.04]) - 0.03 * self._R0[:, 0]
            if np.linalg.norm(p_tool - goal) < 0.01 or t - state[self.T0] > 2.0:
                self._goto(state, self.APPROACH, t)
            return state, self._free(_approach(p_tool, goal))

        if phase == self.RELEASE and t - state[self.T0] < EASE_OFF_TIME:
            # Ease the push off, as a person does: a sudden release lets the pressed contacts
            # spring the item back off the wall. The hand follows the finger meanwhile (no
            # spring), so that an item still turning does not pinch the finger.
            ease = 1.0 - (t - state[self.T0]) / EASE_OFF_TIME
            return state, HandTarget(position=p_tool, rotation=self._R_tool,
                                     normal=_unit(p_pivot - p_face),
                                     normal_force=ease * self._push_and_lead(
                                         state[self.RETRIES])[0],
                                     stiffness=PIVOT_STIFFNESS, stiffness_normal=ALONG_STIFFNESS,
                                     damping=PIVOT_DAMPING)

        if phase == self.RELEASE:  # lift the finger off the standing item
            goal = state[self.POINT] + np.array([0.0, 0.0, 0.05])
            if np.linalg.norm(p_tool - goal) < 0.01 or t - state[self.T0] > 2.0:
                self._goto(state, self.RETREAT, t)
            return state, self._free(_approach(p_tool, goal, 0.08))

        goal = state[self.POINT] + np.array([0.0, 0.0, 0.08]) - 0.08 * self._R0[:, 0]
        if phase == self.RETREAT and np.linalg.norm(p_tool - goal) < 0.01:
            self._goto(state, self.DONE, t)
        return state, self._free(_approach(p_tool, goal))

    def _wall_gap(self, body_poses) -> float:
        """Distance from the item's +x side (its feet) to the wall's face [m]."""
        X_FI_origin = body_poses[self._fixture_index].inverse() @ \
            body_poses[self._item_index].translation()
        return float(-X_FI_origin[0])


def lift_force(item: ItemSpec) -> float:
    """The upward pull at the far top edge that holds the item's weight about its pivot [N]."""
    return pivot_weight_torque(item) / -far_top_edge(item)[0]


def finger_friction(item: ItemSpec) -> float:
    """The finger-item friction coefficient (Drake combines two as 2 mu1 mu2 / (mu1 + mu2))."""
    return 2.0 * item.mu * FINGER_MU / (item.mu + FINGER_MU)


def least_lifting_push(item: ItemSpec) -> float:
    """The push into the far face whose friction just holds the lift (lift_force) [N]: a
    weaker push cannot tip the item."""
    return lift_force(item) / finger_friction(item)


def draw_style(rng: np.random.Generator, item: ItemSpec, config, *,
               light_fixture: bool = False) -> FlipStyle:
    """A person's variation, drawn uniformly from the config's ranges, within what suits the
    item: at least enough push for the friction to lift it (mu_finger-item * push > 3 x the
    lift), at most what a thin item takes before the soft finger tip rolls over its edge; on
    a light fixture (which a firm push slides away) the person pushes at the low end."""
    lo, hi = config.pivot_force
    margin = LIGHT_FIXTURE_MARGIN if light_fixture else LIFT_MARGIN
    lo = max(lo, margin * least_lifting_push(item))
    hi = max(lo, min(hi, THIN_FORCE_PER_M * item.thickness))
    if light_fixture:
        hi = min(hi, lo + 0.5)
    return FlipStyle(
        pivot_force=float(rng.uniform(lo, hi)),
        pivot_speed=float(rng.uniform(*config.pivot_speed)),
        slide_force=float(rng.uniform(*config.slide_force)),
        offset=float(rng.uniform(-0.002, 0.002)),
    )
