"""The command line: ``python -m igx_lite {bench,reproduce} ...`` (``--help`` on each)."""

from __future__ import annotations

import argparse
import sys


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m igx_lite",
        description="igx_lite: MADDPG, ICM and I-Go-Explore on partially observable predator-prey.",
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    bench = commands.add_parser("bench", help="measure the kit's speed against a peer")
    bench.add_argument("what", choices=["env"], help="env: this kit's game vs mpe2's simple_tag_v3")
    bench.add_argument("--steps", type=positive_int, default=20_000, help="random joint steps per run (default 20000)")
    bench.add_argument("--repeats", type=positive_int, default=3, help="runs per game; the fastest counts (default 3)")
    bench.add_argument("--seed", type=int, default=0, help="seed of the random actions and resets (default 0)")

    repro = commands.add_parser(
        "reproduce",
        help="run the kit's experiments and write results under data/",
        description="Run the experiments and write results with provenance under --out. "
        "So far: the random-play baselines of the paper's two episode lengths.",
    )
    repro.add_argument("--episodes", type=positive_int, default=1000, help="random episodes per setting (default 1000)")
    repro.add_argument("--seed", type=int, default=0, help="first reset seed; episode k uses seed+k (default 0)")
    repro.add_argument("--out", default="data", help="results folder (default data)")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)  # bad arguments: one message, exit 2
    if args.command == "bench":
        from igx_lite.bench import bench_env, format_env_result

        print(format_env_result(bench_env(steps=args.steps, repeats=args.repeats, seed=args.seed)))
    elif args.command == "reproduce":
        from igx_lite.experiments import reproduce_baselines

        reproduce_baselines(episodes=args.episodes, seed=args.seed, out=args.out, argv=sys.argv)
    return 0


if __name__ == "__main__":
    sys.exit(main())
