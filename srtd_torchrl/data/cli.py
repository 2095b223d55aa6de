"""``srtd-data``: look into a dataset store.

Commands:
    ``srtd-data list ROOT [--verify]``  one line per dataset (counts, source, policy quality)
    ``srtd-data check ROOT``            load and fully validate every dataset; exit 1 if any fails
    ``srtd-data mix ROOT MIX``          which task gets which quality, and whether it is in ROOT
    ``srtd-data clean ROOT``            delete what interrupted writes left (a running writer's stays)

``MIX`` is a name from ``conf/dataset/`` (``mr5_rp3_me2``) or a spec (``"MR 5, RP 3, ME 2"``,
with ``--suite``). Bad input prints one ``file: key: problem`` line and exits with status 2.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from srtd_torchrl.atomic import remove_writers_leftovers, writer_pid, written_by_a_running_process
from srtd_torchrl.data.dataset import remove_stale_temporaries
from srtd_torchrl.data.mix import MixSpec
from srtd_torchrl.data.named_mixes import named_mix
from srtd_torchrl.data.store import DatasetStore, format_listing, stores_under
from srtd_torchrl.envs.suites import get_suite
from srtd_torchrl.errors import exit_on_bad_input
from srtd_torchrl.threads import add_threads_argument, set_threads


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="srtd-data", description=__doc__.split("\n\n")[0])
    add_threads_argument(parser)
    sub = parser.add_subparsers(dest="command", required=True)
    listing = sub.add_parser("list", help="list the datasets of a store")
    listing.add_argument("root")
    listing.add_argument("--verify", action="store_true", help="fully validate each dataset")
    check = sub.add_parser("check", help="validate every dataset of a store")
    check.add_argument("root")
    mix = sub.add_parser("mix", help="show a mix's task-to-quality assignment")
    mix.add_argument("root")
    mix.add_argument("mix", help="a conf/dataset name or a spec like 'MR 5, RP 3, ME 2'")
    mix.add_argument("--suite", default="mt10", help="suite of a spec given inline (default mt10)")
    clean = sub.add_parser("clean", help="delete what interrupted writes left: unfinished datasets in a store, and "
                           "under any folder (a store, a run, an export's folder, a Minari root) the temporary "
                           "files and export staging folders, of writers no longer running")
    clean.add_argument("root")
    return parser


def _run(args: argparse.Namespace) -> int:
    set_threads(args.threads, where="srtd-data", key="--threads")
    store = DatasetStore(args.root)
    if args.command in ("list", "check"):
        stores = [store] if store.is_store() else stores_under(store.root)
        if not stores:
            print(f"no datasets under {store.root}")
            return 0
        if stores != [store]:
            print(f"no store at {store.root} itself; the store(s) below it:")
        problems = False
        for found in stores:
            entries = found.entries(verify=args.command == "check" or args.verify)
            if stores != [store]:
                print(f"\n{found.root}:")
            print(format_listing(entries) if entries else f"no datasets under {found.root}")
            for path in found.unfinished():
                print(_unfinished_line(path))
            problems |= any(e.problem for e in entries)
        return 1 if args.command == "check" and problems else 0
    if args.command == "mix":
        spec = MixSpec.parse(args.mix, suite=args.suite) if " " in args.mix.strip() else named_mix(args.mix)
        suite = get_suite(spec.suite)
        print(f"mix {spec.name} ({spec.label}) on {suite.name}, rule {spec.rule}")
        for task, quality in spec.assign(suite.tasks).items():
            state = "present" if store.exists(suite.name, task, quality) else "MISSING"
            print(f"  {task:<28} {quality:<8} {state}  {store.path(suite.name, task, quality)}")
        return 0
    removed = [p for folder in store.root.glob("*/*") if folder.is_dir() for p in remove_stale_temporaries(folder)]
    removed += remove_writers_leftovers(store.root)
    print(f"removed {len(removed)} temporary file(s) and folder(s)")
    for path in store.unfinished():  # what is left is a running writer's
        print(_unfinished_line(path))
    return 0


def _unfinished_line(path: Path) -> str:
    if written_by_a_running_process(path):
        return f"being written by running process {writer_pid(path)} (left alone): {path}"
    return f"unfinished write (ignored, remove with `srtd-data clean`): {path}"


@exit_on_bad_input("srtd-data")
def main(argv: list[str] | None = None) -> int:
    return _run(_parser().parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
