"""Label a demonstration dataset with the paper's compliance labels, or plot one episode.

    python -m acp_drake.label PATH.zarr [--config FILE.yaml] [--six_d]
    python -m acp_drake.label PATH.zarr --plot EPISODE --out DIR

Labelling computes, for every robot sample of every arm of every episode, the stiffness and the
virtual target (REFERENCE.md section 1) and stores them with their parameters; rerunning
replaces them. `--plot` writes the figures of one episode (its stored labels, or labels
computed with the given parameters if it has none) and stores nothing.
"""

from __future__ import annotations

import argparse
import dataclasses as dc
from pathlib import Path

from acp_drake.cli import UserErrorParser, exit_on_user_error
from acp_drake.dataset import layout, store
from acp_drake.dataset.labelling import (
    LabelSettings,
    episode_labels,
    label_store,
    load_label_settings,
    settings_from_attrs,
)
from acp_drake.errors import UserError


def make_parser() -> argparse.ArgumentParser:
    """The command-line interface of `python -m acp_drake.label`."""
    parser = UserErrorParser(prog="python -m acp_drake.label",
                             description=__doc__.split("\n")[0])
    parser.add_argument("store", type=Path, help="the dataset, PATH.zarr")
    parser.add_argument("--config", type=Path, default=None,
                        help="YAML of LabelConfig fields (window_s, k_max, k_min, f_min, f_max, "
                             "six_d, characteristic_length, edges) and an optional `arms` "
                             "mapping of arm index to the fields that arm sets otherwise")
    parser.add_argument("--six_d", action="store_true",
                        help="the 6-D variant: torques count as forces at a length L")
    parser.add_argument("--plot", default=None, metavar="EPISODE",
                        help="plot this episode (an index or episode_NNNN) instead of labelling")
    parser.add_argument("--out", type=Path, default=None, help="folder of the --plot figures")
    return parser


def episode_by_name(path: Path, which: str) -> str:
    """The name of the episode given as an index or as `episode_NNNN`."""
    names = store.list_episodes(path)
    name = layout.episode_name(int(which)) if which.isdigit() else which
    if name not in names:
        raise UserError(f"{path} has no episode {which!r} (it has {len(names)} episodes)")
    return name


def plot(path: Path, which: str, out: Path, settings: LabelSettings,
         explicit: bool) -> list[Path]:
    """Write the figures of one episode; stored labels unless parameters were given."""
    from acp_drake.dataset.plots import plot_episode  # matplotlib only when plotting

    store.open_store(path)
    name = episode_by_name(path, which)
    episode = store.read_episode(path, name, images=False)
    stored = episode.attrs.get(layout.LABELS_ATTR)
    if stored is not None and not explicit:
        settings = settings_from_attrs(stored)
        labels = [{layout.STIFFNESS: a.stiffness, layout.VIRTUAL_TARGET: a.virtual_target}
                  for a in episode.arms]
    else:
        try:
            labels = episode_labels(episode, settings)
        except ValueError as e:
            raise store.EpisodeError(path, name, f"cannot be labelled: {e}") from None
    if not out.parent.is_dir():
        raise UserError(f"folder does not exist for {out}")
    out.mkdir(exist_ok=True)
    configs = [settings.for_arm(i) for i in range(len(episode.arms))]
    return plot_episode(episode, labels, configs, name, out)


@exit_on_user_error
def main(argv: list[str] | None = None) -> None:
    """Entry point: parse flags, label or plot, report."""
    args = make_parser().parse_args(argv)
    settings = load_label_settings(args.config, six_d=True if args.six_d else None)
    if args.plot is not None:
        if args.out is None:
            raise UserError("--plot needs --out DIR")
        explicit = args.config is not None or args.six_d
        for path in plot(args.store, args.plot, args.out, settings, explicit):
            print(f"wrote {path}")
        return
    if args.out is not None:
        raise UserError("--out goes with --plot")
    report = label_store(args.store, settings)
    print(report.line())
    print(f"label parameters: {dc.asdict(settings.default)}")
    for i, config in sorted(settings.arms.items()):
        changed = {f.name: getattr(config, f.name) for f in dc.fields(config)
                   if getattr(config, f.name) != getattr(settings.default, f.name)}
        print(f"arm {i}: {changed}")


if __name__ == "__main__":
    main()
