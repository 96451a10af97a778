"""When the perturbation push began against when the wiping sponge first touched the vase.

    python bench/wipe_push_timing.py [--policy acp[,stiff,...|teacher]]
        [--scenario perturb_after_contact] [--seed-base 1040000] [--seeds 8]

Runs each seed's episode as an evaluation trial is run, up to the push and the sponge's first
contact (MarkCleaner's: its hydroelastic patch on the vase with the sensor above the contact
force), and prints per seed: the first reading of the wiping sensor above the contact force,
that first contact, the push's start, and (in perturb_after_contact) when its trigger as used
before ea272a3 would have pushed (the first reading above the contact force at least 0.6 s
after the first one, sensor alone). The episodes agree until a push, so that replayed time is
exact wherever it precedes the push that ran (marked "exact"). Both read what the trigger
reads: a probe system samples the sensor and the cleaner's contact flag at the trigger's
instants. Last, per policy, how many pushes came before the first contact or as it came
(within one sample), how many replayed ones would have, and when the first reading came; with
several policies, the same over all of them.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from acp_drake.cli import exit_on_user_error
from acp_drake.config import WIPE_SCENARIOS
from acp_drake.errors import UserError
from acp_drake.evaluation.runner import Trial, trial_scenario
from acp_drake.policy.shipped import policy_file
from acp_drake.run import load_trained_policy
from acp_drake.tasks.episode_simulator import advance_to, episode_simulator
from acp_drake.tasks.wipe_episode import build_wipe_episode

STEP = 0.01  # [s], the push trigger's period, and the probe's
OLD_DELAY = 0.6  # [s], the trigger's delay after its first reading


class TriggerProbe(LeafSystem):
    """Reads, every STEP, what the push trigger reads at the same instant (a periodic update
    sees the state before that instant's updates): the wiping sensor's force and the cleaner's
    contact flag, kept in `samples` as (time, force, in_contact)."""

    def __init__(self) -> None:
        super().__init__()
        self.samples: list[tuple[float, float, bool]] = []
        self._wrench = self.DeclareVectorInputPort("wrench_world", 6)
        self._contact = self.DeclareVectorInputPort("in_contact", 1)
        self.DeclarePeriodicDiscreteUpdateEvent(STEP, 0.0, self._sample)

    def _sample(self, context, discrete_state) -> None:
        self.samples.append((context.get_time(),
                             float(np.linalg.norm(self._wrench.Eval(context)[:3])),
                             bool(self._contact.Eval(context)[0] > 0.5)))


def push_timing(policy_name: str, scenario_name: str, seed: int, duration: float) -> dict:
    """The episode's first sensor reading above the contact force, first contact, push start
    and the replayed pre-ea272a3 push (None: none within `duration`)."""
    path = None if policy_name == "teacher" else policy_file(policy_name, "wipe")
    policy = None if path is None else load_trained_policy(path, "wipe")
    scenario = trial_scenario(Trial("wipe", policy_name, str(path or "teacher"), scenario_name,
                                    seed, duration))
    on_force = scenario.wipe.contact_on_force
    with tempfile.TemporaryDirectory() as workdir:
        builder = DiagramBuilder()
        episode = build_wipe_episode(builder, scenario, Path(workdir), policy=policy)
        probe = builder.AddSystem(TriggerProbe())
        builder.Connect(episode.station.arms[0].sensor.GetOutputPort("wrench_world"),
                        probe.GetInputPort("wrench_world"))
        builder.Connect(episode.cleaner.GetOutputPort("in_contact"),
                        probe.GetInputPort("in_contact"))
        simulator = episode_simulator(scenario, builder.Build(), episode)
        context = simulator.get_mutable_context()
        push = episode.push
        start, t = -1.0, 0.0
        while t < duration:
            t = min(duration, t + 0.1)
            ended = advance_to(simulator, t)
            start = float(push.GetOutputPort("push_time").Eval(
                push.GetMyContextFromRoot(context))[0])
            if ended or (start >= 0.0 and any(c for _, _, c in probe.samples)):
                break
    times = np.array([s[0] for s in probe.samples])
    force = np.array([s[1] for s in probe.samples])
    touching = times[np.array([s[2] for s in probe.samples], dtype=bool)]
    above = times[force > on_force]
    first = float(above[0]) if above.size else None
    old = None if scenario_name != "perturb_after_contact" else next(
        (float(t) for t in above if t - above[0] > OLD_DELAY), None)
    return {"first_reading": first, "first_contact": float(touching[0]) if touching.size else None,
            "push": start if start >= 0.0 else None, "old_push": old,
            "exact": old is not None and (start < 0.0 or old <= start)}


def before(rows: list[dict], key: str) -> tuple[int, int]:
    """How many of `rows` pushed (by `key`) before their first contact (or with none), and how
    many as it came: within a STEP of the cleaner's flag, which lags the contact by one."""
    early = at = 0
    for r in rows:
        if r[key] is None:
            continue
        if r["first_contact"] is None or r[key] < r["first_contact"] - 1.5 * STEP:
            early += 1
        elif r[key] <= r["first_contact"] + 1e-9:
            at += 1
    return early, at


def summary(label: str, rows: list[dict]) -> str:
    """The per-policy (or overall) line: where the pushes and the replayed ones came against
    the first contact, and how early the first reading above the contact force came."""
    (early, at), (old_early, old_at) = before(rows, "push"), before(rows, "old_push")
    firsts = [r["first_reading"] for r in rows if r["first_reading"] is not None]
    free_air = sum(r["first_reading"] is not None and r["first_contact"] is not None
                   and r["first_reading"] < r["first_contact"] - 1.5 * STEP for r in rows)
    reading = (f"; the first reading above the contact force came before the first contact "
               f"in {free_air}, at {np.median(firsts):.2f} s median, {max(firsts):.2f} s at "
               f"the latest") if firsts else ""
    return (f"{label}: of {len(rows)} pushes {early} came before the first contact and {at} "
            f"as it came; with the pre-ea272a3 trigger {old_early} and {old_at} (its replay "
            f"exact in {sum(r['exact'] for r in rows)}){reading}")


def fmt(value: float | None) -> str:
    return "   -  " if value is None else f"{value:6.2f}"


@exit_on_user_error
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", default="acp", help="NAME[,NAME...], a path or teacher")
    parser.add_argument("--scenario", default="perturb_after_contact")
    parser.add_argument("--seed-base", type=int, default=1_040_000)
    parser.add_argument("--seeds", type=int, default=8)
    parser.add_argument("--duration", type=float, default=14.0)
    args = parser.parse_args()
    if args.scenario not in ("perturb_before_contact", "perturb_after_contact"):
        raise UserError(f"--scenario must be a perturbation scenario "
                        f"(perturb_before_contact or perturb_after_contact), not {args.scenario!r}"
                        if args.scenario in WIPE_SCENARIOS else
                        f"unknown wiping scenario {args.scenario!r}")
    print("policy                   seed  first reading  first contact   push  old push [s]")
    names, every = args.policy.split(","), []
    for name in names:
        rows = []
        for seed in range(args.seed_base, args.seed_base + args.seeds):
            r = push_timing(name, args.scenario, seed, args.duration)
            rows.append(r)
            print(f"{name[-22:]:22s} {seed:8d}  {fmt(r['first_reading'])}         "
                  f"{fmt(r['first_contact'])}        {fmt(r['push'])}  {fmt(r['old_push'])}"
                  f"{'  exact' if r['exact'] else ''}", flush=True)
        print(summary(name, rows), flush=True)
        every += rows
    if len(names) > 1:
        print(summary("all", every))


if __name__ == "__main__":
    main()
