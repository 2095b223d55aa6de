"""``srtd-export`` and ``srtd-import``: datasets to and from Minari, D4RL-style HDF5 and TorchRL dumps.

Examples::

    srtd-export hdf5    data out/mr5_rp3_me2.hdf5 --mix mr5_rp3_me2
    srtd-export minari  data srtd/mt10-reach-mr-v0 --task reach-v3 --quality MR --root minari_datasets
    srtd-export torchrl data out/mr10_buffer --mix mr10
    srtd-import hdf5    other.hdf5 data --task reach-v3 --quality MR
    srtd-import minari  srtd/mt10-reach-mr-v0 data --task reach-v3 --quality ME --root minari_datasets

Bad input prints one ``file: key: problem`` line and exits with status 2.
"""

from __future__ import annotations

import argparse
import sys

from srtd_torchrl.data.exchange.hdf5 import export_hdf5, import_hdf5
from srtd_torchrl.data.exchange.minari_io import export_minari, import_minari
from srtd_torchrl.data.exchange.replay_dump import export_replay_buffer
from srtd_torchrl.data.mix_data import load_mix
from srtd_torchrl.data.named_mixes import named_mix
from srtd_torchrl.data.store import DatasetStore
from srtd_torchrl.errors import SrtdError, exit_on_bad_input
from srtd_torchrl.threads import add_threads_argument, set_threads


def _selection(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("data_root")
    parser.add_argument("target", help="output file or folder (hdf5, torchrl) or Minari dataset id (minari)")
    parser.add_argument("--mix", help="a conf/dataset name: export the whole mix")
    parser.add_argument("--task", help="export one dataset: its task ...")
    parser.add_argument("--quality", help="... and quality")
    parser.add_argument("--suite", default="mt10")
    parser.add_argument("--root", help="Minari datasets folder (default: Minari's own)")
    add_threads_argument(parser)


def _datasets(args: argparse.Namespace):
    store = DatasetStore(args.data_root)
    if args.mix:
        return store, load_mix(store, named_mix(args.mix))
    if not (args.task and args.quality):
        raise SrtdError("srtd-export", "--mix/--task", "give --mix NAME, or --task and --quality")
    return store, store.load(args.suite, args.task, args.quality)


@exit_on_bad_input("srtd-export")
def _export(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(prog="srtd-export", description="Export datasets for other libraries.")
    parser.add_argument("format", choices=["hdf5", "minari", "torchrl"])
    parser.add_argument("--batch-size", type=int, default=256, help="torchrl: the batch the dump samples (default 256)")
    _selection(parser)
    args = parser.parse_args(argv)
    set_threads(args.threads, where="srtd-export", key="--threads")
    _, selected = _datasets(args)
    datasets = list(selected.datasets) if args.mix else [selected]
    if args.format == "hdf5":
        print(f"wrote {export_hdf5(datasets, args.target)}")
    elif args.format == "minari":
        dataset = export_minari(datasets, args.target, root=args.root)
        print(f"created Minari dataset {args.target} ({dataset.total_episodes} episodes)")
    else:
        buffer = export_replay_buffer(selected.data, args.target, batch_size=args.batch_size)
        capacity = selected.data.batch_size[0]
        print(f"wrote {buffer}: TensorDictReplayBuffer(storage=LazyMemmapStorage({capacity})).loads('{buffer}') "
              f"opens it, sampling {args.batch_size}")


@exit_on_bad_input("srtd-import")
def _import(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(prog="srtd-import", description="Import outside data into the store.")
    parser.add_argument("format", choices=["hdf5", "minari"])
    parser.add_argument("source", help="an HDF5 file or a Minari dataset id")
    parser.add_argument("data_root")
    parser.add_argument("--task", required=True)
    parser.add_argument("--quality", required=True)
    parser.add_argument("--suite", default="mt10")
    parser.add_argument("--root", help="Minari datasets folder")
    add_threads_argument(parser)
    args = parser.parse_args(argv)
    set_threads(args.threads, where="srtd-import", key="--threads")
    store = DatasetStore(args.data_root)
    where = dict(store=store, suite=args.suite, task=args.task, quality=args.quality)
    dataset = import_hdf5(args.source, **where) if args.format == "hdf5" else import_minari(args.source, root=args.root,
                                                                                            **where)
    print(f"wrote {dataset.path} ({dataset.metadata.num_episodes} episodes)")


def export_main(argv: list[str] | None = None) -> None:
    _export(argv if argv is not None else sys.argv[1:])


def import_main(argv: list[str] | None = None) -> None:
    _import(argv if argv is not None else sys.argv[1:])
