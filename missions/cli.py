"""The ``spot-compose`` command line: run a mission, print a tree, benchmark a mission."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import py_trees

from missions.runner import MISSIONS, RunOptions, build_tree, run_mission


class ProgressPrinter:
    """Prints each leaf as it starts and finishes: the tree's progress, live."""

    def __init__(self) -> None:
        self._last: dict[int, str] = {}

    def __call__(self, root: py_trees.behaviour.Behaviour, tick: int) -> None:
        for node in root.iterate():
            status, before = node.status.value, self._last.get(id(node))
            self._last[id(node)] = status
            if node.children or status == before or status == "INVALID":
                continue
            detail = f" - {node.feedback_message}" if status != "RUNNING" and node.feedback_message else ""
            print(f"  [tick {tick:5d}] {node.name}: {status}{detail}", flush=True)


def _run(args: argparse.Namespace) -> int:
    from missions.simulation import simulated_site
    from perception.text_encoder import MiniLMEncoder
    from robot.sim.zero_shot import SimulatedZeroShotDetector

    if not args.query.strip():
        print("error: the query is empty; say what to fetch, e.g. \"watering can\"", file=sys.stderr)
        return 2
    encoder = MiniLMEncoder()
    search = args.mission == "search"
    try:
        site = simulated_site(args.seed, query=args.query, scene=args.scene, search=search,
                              text_encoder=encoder)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(f"spot-compose: {args.mission} '{args.query}' on the SIMULATED robot "
          f"(seed {args.seed}, scan {site.scan_folder})")
    perception = {"text_encoder": lambda: encoder}
    if search:
        perception["zero_shot"] = lambda: SimulatedZeroShotDetector(site.robot, seed=args.seed)
    options = RunOptions(recovery=not args.no_recovery, logs_dir=args.logs, viewer_url=args.viewer,
                         seed=args.seed, on_tick=ProgressPrinter(), perception=perception)
    result = run_mission(args.mission, args.query, site.robot, site.scan_folder, options)
    print()
    print(result.summary())
    if result.recording is not None:
        print(f"\nrecording: {result.recording}\nopen it with:  rerun {result.recording}")
    return 0 if result.success else 1


def _tree(args: argparse.Namespace) -> int:
    tree = build_tree(args.mission)
    print(py_trees.display.unicode_tree(tree, show_status=False))
    return 0


def _bench(args: argparse.Namespace) -> int:
    from missions.bench import run_bench

    return run_bench(args.mission, trials=args.trials, seed=args.seed, recovery=not args.no_recovery,
                     json_path=args.json, record=args.record)


def parser() -> argparse.ArgumentParser:
    top = argparse.ArgumentParser(prog="spot-compose", description=__doc__)
    commands = top.add_subparsers(dest="command", required=True)

    run = commands.add_parser("run", help="run a mission (on the built-in simulator)")
    run.add_argument("mission", choices=MISSIONS)
    run.add_argument("query", help='what to look for, e.g. "watering can"')
    run.add_argument("--seed", type=int, default=0, help="seed of the simulated room and noise")
    run.add_argument("--scene", type=Path, help="a scan folder written by the simulator")
    run.add_argument("--viewer", metavar="URL", help="also stream to a live Rerun viewer at URL")
    run.add_argument("--logs", type=Path, default=Path("logs"), help="where recordings go")
    run.add_argument("--no-recovery", action="store_true", help="turn retries and fallbacks off")
    run.set_defaults(handler=_run)

    tree = commands.add_parser("tree", help="print a mission's behaviour tree")
    tree.add_argument("mission", choices=MISSIONS)
    tree.set_defaults(handler=_tree)

    bench = commands.add_parser("bench", help="benchmark a mission over seeded simulated trials")
    bench.add_argument("mission", choices=MISSIONS)
    bench.add_argument("--trials", type=int, default=30)
    bench.add_argument("--seed", type=int, default=0, help="first seed; trials use S, S+1, ...")
    bench.add_argument("--no-recovery", action="store_true", help="turn retries and fallbacks off")
    bench.add_argument("--json", type=Path, help="write the results as JSON here")
    bench.add_argument("--record", action="store_true", help="also write a recording per trial")
    bench.set_defaults(handler=_bench)
    return top


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    return args.handler(args)


if __name__ == "__main__":
    sys.exit(main())
