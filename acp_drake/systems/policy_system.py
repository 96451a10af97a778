"""The learned policy in the diagram: a 10 Hz LeafSystem that observes the wrist cameras, tool
poses and force encodings, re-plans in a receding horizon, and streams the waypoints.

Each tick (every `period`, 0.1 s, `tick_offset` after the camera's and sensor's samples, so
that it sees the frame captured at this tick rather than the previous one; before the first
tick it holds the initial pose) it appends the newest image, pose and force encoding to its
observation history. Every `execute_steps` ticks it asks the policy for a new plan of `horizon`
waypoints, `period` apart, starting from the waypoint the previous plan had just reached, so the
commands stay continuous; with `crossfade_steps` > 0 the new plan's first waypoints are also
cross-faded from the old plan's. Between ticks the outputs are evaluated from the time, read by
the 500 Hz controller at its own rate, by `waypoint_interpolation` (acp_drake.policy.
interpolation): "pose" (the authors') interpolates the reference pose and the virtual target
(position linearly, orientation by slerp) from the last waypoint to the next and holds the k of
the waypoint being approached; "force" interpolates the reference pose, k geometrically and the
spring force k (virtual - reference) linearly, so that the commanded force stays between the
two waypoints'. The outputs are what `ComplianceDecoder` takes (REFERENCE.md section 2). A
re-plan's observation also carries what the replaced plan still commands over the new plan's
first waypoints ('previous_plan'), for a policy that chooses among sampled plans by it.
"""

from __future__ import annotations

import dataclasses as dc
from collections.abc import Sequence

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, Context, LeafSystem, State
from pydrake.systems.sensors import ImageRgba8U

from acp_drake.learning.spectrogram import spectrogram_shape
from acp_drake.policy.interpolation import (
    WAYPOINT_INTERPOLATIONS,
    crossfade_weights,
    interpolate_compliant,
    interpolate_pose,
)

FORCE_INPUTS = ("spectrogram", "wrench_buffer", "none")
_IDENTITY_POSE = np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0])


@dc.dataclass
class _Memory:
    """The system's abstract state: observation history and the plan being executed."""

    # (cameras, (n_obs_images - 1) image_stride + 1, H, W, 3) uint8: every tick's frame,
    # oldest first; the observation takes every image_stride-th, ending at the newest.
    images: np.ndarray
    poses: np.ndarray  # (arms, n_obs_poses, 7), oldest first
    ticks: int = 0  # ticks so far
    plans: int = 0  # plans made so far
    plan_time: float = 0.0  # when the current plan started [s]
    ticks_in_plan: int = 0  # ticks since the current plan started
    # Waypoint 0 is where the plan starts (the previous command); 1..H are predicted.
    reference: np.ndarray | None = None  # (arms, H + 1, 7)
    virtual: np.ndarray | None = None  # (arms, H + 1, 7)
    stiffness: np.ndarray | None = None  # (arms, H + 1)


class PolicySystem(LeafSystem):
    """Runs `policy.predict_action(obs) -> dict` in the diagram (see the module doc).

    `obs` is {'images': (cameras, n_obs_images, H, W, 3) uint8, 'poses': (arms, n_obs_poses, 7),
    'force': (arms, *force_shape) or (arms, wrench_buffer_size, 6)}, oldest first, and from
    the second plan on 'previous_plan' ({'reference_pose', 'virtual_target'}: (arms, m, 7));
    the policy returns world 'reference_pose' (arms, H, 7), 'virtual_target' (arms, H, 7) and
    'stiffness' (arms, H) for the waypoints period, 2 period, ... after the tick. Any object
    with that method works (tests use a fake); `from_policy` builds one for a trained
    ACPPolicy.

    Input ports, per camera c and arm a (names from `camera_names`, `arm_names`):
      {c}_color_image: ImageRgba8U (an RgbdSensor's color_image);
      {a}_pose: 7-vector tool pose [x y z qw qx qy qz] (the station's TcpPose);
      {a}_force: the SpectrogramEncoder's output (force_input "spectrogram") or the sensor's
        wrench_buffer ("wrench_buffer"); absent for "none".
    Output ports, per arm: {a}_reference_pose (7), {a}_virtual_target (7), {a}_stiffness_k (1),
    and plan_count (1), the number of plans made. Ticks fall at tick_offset + k period.
    """

    def __init__(self, policy, *, arm_names: Sequence[str],
                 camera_names: Sequence[str] | None = None, force_input: str = "spectrogram",
                 horizon: int = 16, execute_steps: int = 8, crossfade_steps: int = 0,
                 waypoint_interpolation: str = "pose", period: float = 0.1,
                 n_obs_images: int = 2, image_stride: int = 1, n_obs_poses: int = 3,
                 image_size: Sequence[int] = (96, 96),
                 force_shape: Sequence[int] = spectrogram_shape(), wrench_buffer_size: int = 1000,
                 k_high: float = 5000.0, decoder_k_high: float | Sequence[float] | None = None,
                 tick_offset: float = 0.001, seed: int | None = None) -> None:
        super().__init__()
        if force_input not in FORCE_INPUTS:
            raise ValueError(f"force_input must be one of {FORCE_INPUTS}, got {force_input!r}")
        if not 0 < execute_steps <= horizon:
            raise ValueError(f"execute_steps must be in [1, horizon={horizon}], got "
                             f"{execute_steps}")
        if not 0 <= crossfade_steps <= horizon:
            raise ValueError(f"crossfade_steps must be in [0, horizon={horizon}], got "
                             f"{crossfade_steps}")
        if waypoint_interpolation not in WAYPOINT_INTERPOLATIONS:
            raise ValueError(f"waypoint_interpolation must be one of {WAYPOINT_INTERPOLATIONS}, "
                             f"got {waypoint_interpolation!r}")
        if n_obs_images < 1 or image_stride < 1:
            raise ValueError(f"n_obs_images and image_stride must be >= 1, got {n_obs_images} "
                             f"and {image_stride}")
        self._policy = policy
        self.image_stride = image_stride
        # With a seed, a policy that has `reseed(seed)` is reseeded at every initialisation,
        # so that the same episode seed gives the same plans.
        self._seed = seed
        # Optional: policy.observe(obs) on ticks without a re-plan (e.g. to encode the newest
        # frames once, as they arrive, instead of all of them at the next re-plan).
        self._observe_hook = getattr(policy, "observe", None)
        self.arm_names = list(arm_names)
        self.camera_names = list(self.arm_names if camera_names is None else camera_names)
        self.force_input = force_input
        self.horizon, self.execute_steps, self.period = horizon, execute_steps, period
        self.crossfade_steps, self.waypoint_interpolation = crossfade_steps, waypoint_interpolation
        self.k_high = k_high
        # Each arm's ComplianceDecoder k_high (a baseline's uniform stiffness, or per arm).
        decoder_k_high = k_high if decoder_k_high is None else decoder_k_high
        self.decoder_k_highs = ([float(decoder_k_high)] * len(self.arm_names)
                                if np.isscalar(decoder_k_high) else
                                [float(k) for k in decoder_k_high])
        if len(self.decoder_k_highs) != len(self.arm_names):
            raise ValueError(f"decoder_k_high needs one value per arm ({len(self.arm_names)}), "
                             f"got {len(self.decoder_k_highs)}")
        h, w = image_size
        self._force_shape = (tuple(force_shape) if force_input == "spectrogram"
                             else (wrench_buffer_size, 6))
        self._images = [self.DeclareAbstractInputPort(f"{c}_color_image",
                                                      AbstractValue.Make(ImageRgba8U(w, h)))
                        for c in self.camera_names]
        self._poses = [self.DeclareVectorInputPort(f"{a}_pose", 7) for a in self.arm_names]
        self._forces = []
        if force_input != "none":
            size = int(np.prod(self._force_shape))
            self._forces = [self.DeclareVectorInputPort(f"{a}_force", size)
                            for a in self.arm_names]
        kept = (n_obs_images - 1) * image_stride + 1
        initial = _Memory(images=np.zeros((len(self.camera_names), kept, h, w, 3), np.uint8),
                          poses=np.tile(_IDENTITY_POSE, (len(self.arm_names), n_obs_poses, 1)))
        self._state = self.DeclareAbstractState(AbstractValue.Make(initial))
        self.DeclareInitializationUnrestrictedUpdateEvent(self._hold)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, tick_offset, self._tick)
        deps = {self.time_ticket(), self.abstract_state_ticket(self._state)}
        self._memo: tuple | None = None
        for i, a in enumerate(self.arm_names):
            self.DeclareVectorOutputPort(f"{a}_reference_pose", 7, self._output(i, 0), deps)
            self.DeclareVectorOutputPort(f"{a}_virtual_target", 7, self._output(i, 1), deps)
            self.DeclareVectorOutputPort(f"{a}_stiffness_k", 1, self._output(i, 2), deps)
        self.DeclareVectorOutputPort("plan_count", 1, self._calc_plans,
                                     {self.abstract_state_ticket(self._state)})

    @classmethod
    def from_policy(cls, policy, *, arm_names: Sequence[str],
                    camera_names: Sequence[str] | None = None,
                    execute_steps: int | None = None,
                    tick_offset: float = 0.001, seed: int | None = None) -> PolicySystem:
        """A PolicySystem shaped by a trained ACPPolicy's config (`policy.config`); `seed`
        seeds its sampling noise at each initialisation."""
        cfg = policy.config
        if len(arm_names) != cfg.n_arms:
            raise ValueError(f"the policy drives {cfg.n_arms} arm(s), got {list(arm_names)}")
        # fft_conv computes its spectrogram in the policy, from the buffer it also reads the
        # newest samples of (with the same function as the SpectrogramEncoder).
        force = {"fft": "spectrogram", "conv": "wrench_buffer", "fft_conv": "wrench_buffer",
                 "none": "none"}
        return cls(policy, arm_names=arm_names,
                   camera_names=camera_names or list(arm_names)[:cfg.n_cameras],
                   force_input=force[cfg.force_encoder],
                   force_shape=spectrogram_shape(cfg.spectrogram), horizon=cfg.horizon,
                   execute_steps=execute_steps or cfg.execute_steps,
                   crossfade_steps=cfg.crossfade_steps,
                   waypoint_interpolation=cfg.waypoint_interpolation, period=cfg.obs_dt,
                   n_obs_images=cfg.n_obs_images, image_stride=cfg.image_stride,
                   n_obs_poses=cfg.n_obs_poses,
                   image_size=cfg.image_size, k_high=cfg.k_high,
                   decoder_k_high=cfg.decoder_k_highs, tick_offset=tick_offset, seed=seed)

    # -- the 10 Hz tick ------------------------------------------------------------------

    def _hold(self, context: Context, state: State) -> None:
        """At initialisation: reseed the policy's sampling; command the measured poses until
        the first plan."""
        if self._seed is not None and hasattr(self._policy, "reseed"):
            self._policy.reseed(self._seed)
        memory: _Memory = context.get_abstract_state(self._state).get_value()
        poses = np.stack([np.array(p.Eval(context), dtype=float) for p in self._poses])
        hold = np.repeat(poses[:, None], 2, axis=1)
        state.get_mutable_abstract_state(self._state).set_value(dc.replace(
            memory, plan_time=context.get_time(), reference=hold, virtual=hold.copy(),
            stiffness=np.full((len(self._poses), 2), self.k_high)))

    def _observe(self, context: Context, memory: _Memory) -> tuple[np.ndarray, np.ndarray]:
        """(images, poses) histories with the newest observation appended."""
        first = memory.ticks == 0
        images = memory.images.copy()
        for c, port in enumerate(self._images):
            frame = np.array(port.Eval(context).data[:, :, :3], dtype=np.uint8)
            images[c] = frame if first else np.concatenate([images[c, 1:], frame[None]])
        poses = memory.poses.copy()
        for a, port in enumerate(self._poses):
            pose = np.array(port.Eval(context), dtype=float)
            poses[a] = pose if first else np.concatenate([poses[a, 1:], pose[None]])
        return images, poses

    def _history(self, images: np.ndarray) -> np.ndarray:
        """The observed frames: every image_stride-th kept frame, ending at the newest."""
        return images[:, ::-1][:, ::self.image_stride][:, ::-1]

    def _tick(self, context: Context, state: State) -> None:
        memory: _Memory = context.get_abstract_state(self._state).get_value()
        t = context.get_time()
        images, poses = self._observe(context, memory)
        new = dc.replace(memory, images=images, poses=poses, ticks=memory.ticks + 1,
                         ticks_in_plan=memory.ticks_in_plan + 1)
        if memory.plans == 0 or memory.ticks_in_plan + 1 >= self.execute_steps:
            new = self._replan(context, t, new, memory)
        elif self._observe_hook is not None:
            self._observe_hook({"images": self._history(images), "poses": poses})
        state.get_mutable_abstract_state(self._state).set_value(new)

    def _replan(self, context: Context, t: float, new: _Memory, old: _Memory) -> _Memory:
        """A new plan from the current observation, starting at the current command."""
        obs = {"images": self._history(new.images), "poses": new.poses}
        if self._forces:
            obs["force"] = np.stack([np.asarray(p.Eval(context)).reshape(self._force_shape)
                                     for p in self._forces])
        if old.plans > 0:
            obs["previous_plan"] = self._remaining(old, t)
        plan = self._policy.predict_action(obs)
        ref = np.asarray(plan["reference_pose"], dtype=float)
        virt = np.asarray(plan["virtual_target"], dtype=float)
        k = np.asarray(plan["stiffness"], dtype=float)
        n_arms = len(self.arm_names)
        if ref.shape[0] != n_arms or ref.shape[1] < self.execute_steps or ref.shape[2:] != (7,) \
                or virt.shape != ref.shape or k.shape != ref.shape[:2]:
            raise ValueError(f"predict_action returned reference {ref.shape}, virtual "
                             f"{virt.shape}, stiffness {k.shape}; expected ({n_arms}, H, 7), "
                             f"({n_arms}, H, 7), ({n_arms}, H) with H >= {self.execute_steps}")
        start_ref, start_virt, start_k = self._command(old, t)
        if self.crossfade_steps > 0 and old.plans > 0:
            ref, virt, k = self._crossfade(old, t, ref, virt, k)
        return dc.replace(new, plans=old.plans + 1, plan_time=t, ticks_in_plan=0,
                          reference=np.concatenate([start_ref[:, None], ref], axis=1),
                          virtual=np.concatenate([start_virt[:, None], virt], axis=1),
                          stiffness=np.concatenate([start_k[:, None], k], axis=1))

    def _remaining(self, old: _Memory, t: float) -> dict[str, np.ndarray]:
        """The replaced plan's reference poses and virtual targets (arms, m, 7) at the times
        t + period, ..., t + m period of the new plan's first waypoints that it still covers
        (m = horizon - execute_steps when re-planning on time)."""
        end = old.plan_time + (old.reference.shape[1] - 1) * self.period
        m = max(0, int(np.floor((end - t) / self.period + 1e-6)))
        commands = [self._command(old, t + j * self.period) for j in range(1, m + 1)]
        arms = len(self.arm_names)
        return {key: (np.stack([c[i] for c in commands], axis=1) if commands
                      else np.zeros((arms, 0, 7)))
                for i, key in enumerate(("reference_pose", "virtual_target"))}

    def _crossfade(self, old: _Memory, t: float, ref: np.ndarray, virt: np.ndarray,
                   k: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The new plan with its first `crossfade_steps` waypoints cross-faded from the old
        plan's commands at the same times (held at its last waypoint past its end)."""
        m = min(self.crossfade_steps, ref.shape[1])
        # Just before waypoint j's time: the old plan's pose there and the k it holds on the
        # way to it, as the new plan's k[j] is held on the way to waypoint j.
        old_cmds = [self._command(old, t + (j - 1e-6) * self.period) for j in range(1, m + 1)]
        old_ref, old_virt, old_k = (np.stack([c[i] for c in old_cmds], axis=1) for i in range(3))
        w = crossfade_weights(self.crossfade_steps, m)
        ref, virt, k = ref.copy(), virt.copy(), k.copy()
        ref[:, :m], virt[:, :m], k[:, :m] = interpolate_compliant(
            old_ref, old_virt, old_k, ref[:, :m], virt[:, :m], k[:, :m], w)
        return ref, virt, k

    # -- outputs, evaluated from the time -------------------------------------------------

    def _command(self, memory: _Memory, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(reference (arms, 7), virtual target (arms, 7), k (arms,)) at time t."""
        s = (t - memory.plan_time) / self.period
        last = memory.reference.shape[1] - 1
        j = int(np.clip(np.floor(s + 1e-9) + 1, 1, last))  # the waypoint being approached
        alpha = float(np.clip(s - (j - 1), 0.0, 1.0))
        if self.waypoint_interpolation == "force":
            return interpolate_compliant(memory.reference[:, j - 1], memory.virtual[:, j - 1],
                                         memory.stiffness[:, j - 1], memory.reference[:, j],
                                         memory.virtual[:, j], memory.stiffness[:, j],
                                         np.full(len(self.arm_names), alpha))
        ref = interpolate_pose(memory.reference[:, j - 1], memory.reference[:, j], alpha)
        virt = interpolate_pose(memory.virtual[:, j - 1], memory.virtual[:, j], alpha)
        return ref, virt, memory.stiffness[:, j]

    def _values(self, context: Context) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        memory: _Memory = context.get_abstract_state(self._state).get_value()
        t = context.get_time()
        key = (t, memory.plans, memory.plan_time, id(memory))
        if self._memo is None or self._memo[0] != key:
            if memory.reference is None:  # before initialisation
                poses = np.tile(_IDENTITY_POSE, (len(self.arm_names), 1))
                value = (poses, poses, np.full(len(self.arm_names), self.k_high))
            else:
                value = self._command(memory, t)
            self._memo = (key, value)
        return self._memo[1]

    def _output(self, arm: int, which: int):
        def calc(context: Context, output: BasicVector) -> None:
            output.SetFromVector(np.atleast_1d(self._values(context)[which][arm]))
        return calc

    def _calc_plans(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector([context.get_abstract_state(self._state).get_value().plans])
