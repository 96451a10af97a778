"""Run one episode of a task in the Drake station and watch it in Meshcat.

    python -m acp_drake.run --task wipe

Reads like Drake's hardware_sim example: scenario -> plant and arms -> command sources ->
visualisation -> Build -> simulator -> seeded random context -> AdvanceTo -> summary.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
from pydrake.geometry import Meshcat, MeshcatParams
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput
from pydrake.visualization import ApplyVisualizationConfig
from tqdm import tqdm

from acp_drake.cli import UserErrorParser, exit_on_user_error, write_atomically
from acp_drake.config import TASKS, Scenario, default_scenario_file, load_scenario
from acp_drake.errors import UserError
from acp_drake.policy.shipped import policy_file, repo_relative, shipped_policy_path
from acp_drake.station.poses import pose_transform
from acp_drake.station.station import Station, add_station
from acp_drake.systems.compliance_decoder import ComplianceDecoder
from acp_drake.systems.scripted_compliance_source import ScriptedComplianceSource
from acp_drake.tasks.episode_simulator import STEP, advance_in_steps, episode_simulator
from acp_drake.tasks.flip_episode import build_flip_episode
from acp_drake.tasks.press_and_slide import press_and_slide_waypoint
from acp_drake.tasks.wipe_episode import build_wipe_episode
from acp_drake.viz.compliance_markers import ComplianceMarkers
from acp_drake.viz.rollout_plot import save_rollout_plot

ROLLOUT_LOG_PERIOD = 0.01  # the stiffness plot's samples [s]


def scripted_start(scenario: Scenario) -> np.ndarray:
    """The scripted path's start point, jittered reproducibly from the scenario's seed."""
    rng = np.random.default_rng(scenario.random_seed)
    jitter = scenario.script.start_jitter
    start = np.asarray(scenario.script.start, dtype=float).copy()
    start[:2] += rng.uniform(-jitter, jitter, size=2)
    return start


def build_diagram(scenario: Scenario, meshcat: Meshcat | None = None):
    """The station plus its command sources (and visualisation when `meshcat` is given).

    Arm 0 follows the scripted press-and-slide; any further arm holds its initial pose stiffly.
    Returns (diagram, station).
    """
    builder = DiagramBuilder()
    script = scenario.script
    start = scripted_start(scenario)
    surface = start[2] + script.tcp_height

    def waypoint(t: float):
        return press_and_slide_waypoint(t, script, start, surface)

    initial = [pose_transform(waypoint(0.0)[0])] + [None] * (len(scenario.arms) - 1)
    station = add_station(builder, scenario, initial_tool_poses=initial)
    for i, arm in enumerate(station.arms):
        name = arm.config.name
        decoder = builder.AddNamedSystem(f"{name}_decoder",
                                         ComplianceDecoder(k_high=script.k_high))
        if i == 0:
            source = builder.AddNamedSystem(f"{name}_script", ScriptedComplianceSource(waypoint))
            ports = [source.GetOutputPort(p) for p in
                     ("reference_pose", "virtual_target", "stiffness_k")]
        else:
            pose0 = np.concatenate([arm.X_WT0.translation(),
                                    arm.X_WT0.rotation().ToQuaternion().wxyz()])
            hold = [builder.AddSystem(ConstantVectorSource(v))
                    for v in (pose0, pose0, np.array([script.k_high]))]
            ports = [h.get_output_port() for h in hold]
        for port, name_in in zip(ports, ("reference_pose", "virtual_target", "stiffness_k"),
                                 strict=True):
            builder.Connect(port, decoder.GetInputPort(name_in))
        builder.Connect(decoder.GetOutputPort("target_pose"),
                        arm.admittance.GetInputPort("target_pose"))
        if i == 0 and script.stiffness_override:
            override = builder.AddSystem(ConstantVectorSource(
                np.asarray(script.stiffness_override, dtype=float)))
            builder.Connect(override.get_output_port(), arm.admittance.GetInputPort("stiffness"))
        else:
            builder.Connect(decoder.GetOutputPort("stiffness"),
                            arm.admittance.GetInputPort("stiffness"))
        if meshcat is not None:
            markers = builder.AddNamedSystem(f"{name}_markers", ComplianceMarkers(
                meshcat, name, scenario.markers))
            builder.Connect(ports[0], markers.GetInputPort("reference_pose"))
            builder.Connect(decoder.GetOutputPort("target_pose"),
                            markers.GetInputPort("virtual_target"))
            builder.Connect(decoder.GetOutputPort("stiffness"), markers.GetInputPort("stiffness"))
    if meshcat is not None:
        ApplyVisualizationConfig(scenario.visualization, builder, meshcat=meshcat)
    return builder.Build(), station


def build_teacher_diagram(scenario: Scenario, workdir: Path, meshcat: Meshcat | None = None,
                          policy=None):
    """The task's scene driven by its simulated kinesthetic teacher or, given a loaded
    `policy`, by that policy. Returns (diagram, episode)."""
    diagram, episode, _ = _build_task_diagram(scenario, workdir, meshcat, policy)
    return diagram, episode


def _build_task_diagram(scenario: Scenario, workdir: Path, meshcat: Meshcat | None = None,
                        policy=None, log_rollout: bool = False):
    """build_teacher_diagram, plus (with `log_rollout`, for a policy) per arm a logger of the
    stiffness that the admittance controller receives and one of the sensor's world wrench, at
    100 Hz. Returns (diagram, episode, [(stiffness logger, wrench logger) per arm])."""
    builder = DiagramBuilder()
    build = build_wipe_episode if scenario.task == "wipe" else build_flip_episode
    episode = build(builder, scenario, workdir, policy=policy)
    loggers = []
    if log_rollout and policy is not None:
        for arm in episode.station.arms:
            decoder = builder.GetSubsystemByName(f"{arm.config.name}_decoder")
            loggers.append(tuple(LogVectorOutput(port, builder, publish_period=ROLLOUT_LOG_PERIOD)
                                 for port in (decoder.GetOutputPort("stiffness"),
                                              arm.sensor.GetOutputPort("wrench_world"))))
    if meshcat is not None:
        ApplyVisualizationConfig(scenario.visualization, builder, meshcat=meshcat)
    return builder.Build(), episode, loggers


def run(*, scenario: Scenario, meshcat: Meshcat | None = None, realtime: bool = False,
        progress: bool = True, camera_png: Path | None = None,
        stiffness_png: Path | None = None) -> dict:
    """Simulate `scenario` for its duration (or until its outcome is settled); return the
    episode summary. With `camera_png`, the wrist cameras' last frames (side by side) are saved
    there (task runs); with `stiffness_png`, the policy's stiffness plot (policy runs)."""
    with tempfile.TemporaryDirectory(prefix="acp_drake_") as workdir:
        return _run(scenario, Path(workdir), meshcat, realtime, progress, camera_png,
                    stiffness_png)


def _run(scenario: Scenario, workdir: Path, meshcat: Meshcat | None, realtime: bool,
         progress: bool, camera_png: Path | None = None,
         stiffness_png: Path | None = None) -> dict:
    episode, loggers, checkpoint = None, [], None
    if scenario.policy == "teacher":
        diagram, episode = build_teacher_diagram(scenario, workdir, meshcat)
        station = episode.station
    elif scenario.policy != "scripted":
        checkpoint = policy_file(scenario.policy, scenario.task)
        policy = load_trained_policy(checkpoint, scenario.task)
        diagram, episode, loggers = _build_task_diagram(scenario, workdir, meshcat, policy=policy,
                                                        log_rollout=stiffness_png is not None)
        station = episode.station
    else:
        diagram, station = build_diagram(scenario, meshcat)
    if stiffness_png is not None and not loggers:
        raise UserError("--stiffness_png needs a policy run (--policy acp or a checkpoint)")
    simulator = episode_simulator(scenario, diagram, episode)
    if realtime:
        simulator.set_target_realtime_rate(1.0)
    context = simulator.get_mutable_context()

    duration = scenario.simulation_duration
    wall_start = time.perf_counter()
    # tqdm shows the bar on a terminal only (disable=None), never in logs.
    with tqdm(total=max(1, round(duration / STEP)), desc=f"simulating {scenario.task}",
              unit="×0.1 s", disable=None if progress else True, leave=False) as bar:
        advance_in_steps(simulator, duration, on_step=bar.update)
    wall = time.perf_counter() - wall_start
    summary = summarize(scenario, station, diagram, context, wall)
    if checkpoint is not None:
        summary["policy_file"] = repo_relative(checkpoint)
    if episode is not None:
        summary.update(episode.summarize(context))
        if camera_png is not None:
            save_camera_frames(episode.cameras, context, camera_png)
    if loggers:
        save_policy_stiffness_plot(stiffness_png, scenario, station, loggers, context, summary)
    return summary


def default_policy(task: str) -> str:
    """What `run --task T` drives the arms with: the shipped ACP policy, or the task's teacher
    where none is shipped for that task."""
    return "acp" if shipped_policy_path(task, "acp").is_file() else "teacher"


def save_policy_stiffness_plot(path: Path, scenario: Scenario, station: Station, loggers: list,
                               context, summary: dict) -> None:
    """The rollout's stiffness plot (viz.rollout_plot) from the per-arm loggers."""
    logs = [(k.FindLog(context), w.FindLog(context)) for k, w in loggers]
    n = min(min(k.num_samples(), w.num_samples()) for k, w in logs)
    if n == 0:
        raise UserError("--stiffness_png: the episode is too short to plot")
    outcome = "success" if summary.get("success") else f"failure: {summary.get('failure')}"
    task_scenario = getattr(scenario, scenario.task).scenario
    save_rollout_plot(path, logs[0][0].sample_times()[:n],
                      [k.data()[:, :n].T for k, _ in logs],
                      [w.data()[:3, :n].T for _, w in logs],
                      [arm.config.name for arm in station.arms],
                      f"{scenario.policy}: {scenario.task} / {task_scenario}, seed "
                      f"{scenario.random_seed} ({outcome})")


def load_trained_policy(path: Path, task: str):
    """The checkpoint's policy (EMA weights, evaluation mode); UserError if it is unreadable or
    was trained for another task."""
    from acp_drake.policy.checkpoint import load_policy  # torch only when a policy runs

    policy = load_policy(path)  # an unreadable or foreign file is a UserError there
    if policy.config.task != task:
        raise UserError(f"{path} is a {policy.config.task} policy, not {task}")
    return policy


def save_camera_frames(cameras: list, context, path: Path) -> None:
    """The cameras' current RGB frames side by side as one PNG, written atomically."""
    if not cameras:
        raise UserError("no wrist cameras in this run (the task's camera.enabled is false)")
    frames = [c.color_image_output_port().Eval(c.GetMyContextFromRoot(context)).data[..., :3]
              for c in cameras]
    ok, png = cv2.imencode(".png", cv2.cvtColor(np.concatenate(frames, axis=1),
                                                cv2.COLOR_RGB2BGR))
    if not ok:
        raise UserError(f"could not encode {path}")
    write_atomically(path, png.tobytes())


def summarize(scenario: Scenario, station: Station, diagram, context, wall_time: float) -> dict:
    """The `--summary` fields of one episode."""
    peaks, tripped = [], False
    for arm in station.arms:
        adm_context = arm.admittance.GetMyContextFromRoot(context)
        peaks.append(float(arm.admittance.GetOutputPort("peak_force").Eval(adm_context)[0]))
        tripped |= bool(arm.admittance.GetOutputPort("force_violation").Eval(adm_context)[0])
    sim_time = context.get_time()
    return {
        "task": scenario.task,
        "policy": scenario.policy,
        "seed": scenario.random_seed,
        "sim_time_s": sim_time,
        "wall_time_s": wall_time,
        "real_time_factor": sim_time / wall_time if wall_time > 0 else float("inf"),
        "peak_force_N": max(peaks),
        "peak_force_per_arm_N": peaks,
        "force_limit_tripped": tripped,
    }


def make_parser() -> argparse.ArgumentParser:
    """The command-line interface of `python -m acp_drake.run`."""
    parser = UserErrorParser(prog="python -m acp_drake.run", description=__doc__.split("\n")[0])
    parser.add_argument("--task", choices=TASKS, default="wipe", help="which task to run")
    parser.add_argument("--scenario_file", type=Path, default=None,
                        help="scenario YAML (default: diagrams/<task>.yaml)")
    parser.add_argument("--scenario_text", default="{}",
                        help="YAML applied on top of the scenario file, e.g. "
                             "'{simulation_duration: 4}'")
    parser.add_argument("--policy", default=None,
                        help="what drives the arms: a shipped policy (acp, acp_conv, stiff, "
                             "compliant: policies/<task>/<variant>.pt), a trained checkpoint "
                             "PATH, teacher (the simulated kinesthetic teacher) or scripted (the "
                             "station's press-and-slide demo). Default: the shipped acp policy "
                             "where the task has one, else teacher; with --scenario_file, the "
                             "file's policy")
    parser.add_argument("--scenario", default=None,
                        help="the task's scenario: wipe: train, small_mark, large_mark, "
                             "perturb_before_contact, perturb_after_contact; flip: train_items, "
                             "unseen_items, push_and_flip, fixture_pose, unstable_fixture")
    parser.add_argument("--seed", type=int, default=None, help="random seed (default: scenario's)")
    parser.add_argument("--duration", type=float, default=None, help="simulated seconds")
    parser.add_argument("--no-meshcat", action="store_true", help="run without visualisation")
    parser.add_argument("--record", type=Path, default=None,
                        help="save the Meshcat animation as a standalone HTML file")
    parser.add_argument("--summary", type=Path, default=None, help="write the summary JSON here")
    parser.add_argument("--camera_png", type=Path, default=None,
                        help="save the wrist cameras' last frames as a PNG (task runs)")
    parser.add_argument("--stiffness_png", type=Path, default=None,
                        help="save the policy's commanded stiffness over the contact force as "
                             "a PNG plot (policy runs)")
    return parser


@exit_on_user_error
def main(argv: list[str] | None = None) -> None:
    """Entry point: parse flags, run, report."""
    args = make_parser().parse_args(argv)
    # Without a scenario file, the task's shipped ACP policy runs (its teacher where none is
    # shipped) unless --policy says otherwise; a scenario file brings its own `policy`.
    policy = args.policy or (None if args.scenario_file else default_policy(args.task))
    scenario_file = args.scenario_file or default_scenario_file(
        args.task, bimanual=policy not in (None, "scripted"))
    scenario = load_scenario(filename=scenario_file, scenario_text=args.scenario_text)
    if args.scenario_file is None:
        scenario.task = args.task
    if args.seed is not None:
        scenario.random_seed = args.seed
    if policy is not None:
        scenario.policy = policy
    if args.scenario is not None:
        getattr(scenario, scenario.task).scenario = args.scenario
    if args.duration is not None:
        scenario.simulation_duration = args.duration
    scenario.validate()
    if args.camera_png is not None and scenario.policy == "scripted":
        raise UserError("--camera_png needs a task run (--policy teacher or a checkpoint): the "
                        "scripted demo has no wrist cameras")
    if args.stiffness_png is not None and scenario.policy in ("teacher", "scripted"):
        raise UserError("--stiffness_png needs a policy run (--policy acp or a checkpoint)")
    for path in (args.record, args.summary, args.camera_png, args.stiffness_png):
        if path is not None and not path.parent.is_dir():
            raise UserError(f"folder does not exist for {path}")
    interactive = sys.stdin.isatty() and sys.stdout.isatty()
    meshcat = None
    if not args.no_meshcat or args.record is not None:
        meshcat = Meshcat(MeshcatParams())
        meshcat.SetCameraPose(camera_in_world=[1.2, -0.9, 0.7], target_in_world=[0.45, 0.0, 0.1])
        print(f"Meshcat: {meshcat.web_url()}", flush=True)
        if args.record is not None:
            meshcat.StartRecording(frames_per_second=30.0)
    summary = run(scenario=scenario, meshcat=meshcat, realtime=interactive and meshcat is not None,
                  camera_png=args.camera_png, stiffness_png=args.stiffness_png)
    if meshcat is not None and args.record is not None:
        meshcat.StopRecording()
        meshcat.PublishRecording()
        write_atomically(args.record, meshcat.StaticHtml())
        print(f"recording written to {args.record}")
    print(json.dumps(summary, indent=2))
    if args.summary is not None:
        write_atomically(args.summary, json.dumps(summary, indent=2) + "\n")
    if interactive and meshcat is not None and not args.no_meshcat:
        input(f"Done. The scene stays up at {meshcat.web_url()}; press Enter to quit.")


if __name__ == "__main__":
    main()
