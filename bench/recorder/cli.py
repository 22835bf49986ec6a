"""The command line of bench.recorder (``python -m bench.recorder``)."""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from bench import recorder as _package
from bench.common import write_json

from .dds import bench_dds
from .suite import bench_suite, find_helper
from .writer import GOAL_MSGS_PER_S, bench_writer

_doc = _package.__doc__


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="bench.recorder",
        description=_doc,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument("--parts", default="writer,dds,suite", help="comma-separated: writer,dds,suite")
    ap.add_argument("--repeats", type=int, default=3, help="repeats of every measurement")
    ap.add_argument("--writer-messages", type=int, default=200_000, help="messages per writer run")
    ap.add_argument("--dds-rates", default="5000,20000,50000,0",
                    help="offered JointStates/s of the dds part (0: as fast as possible)",
                    )  # fmt: skip
    ap.add_argument("--dds-seconds", type=float, default=5.0, help="publishing time per dds run")
    ap.add_argument("--suite-seconds", type=float, default=15.0, help="CPU window per suite run")
    ap.add_argument("--warmup", type=float, default=3.0, help="s after start-up, before a window")
    ap.add_argument("--no-enable", action="store_true",
                    help="suite part: leave the controller disabled (no command frames)",
                    )  # fmt: skip
    ap.add_argument("--domain-id", type=int, default=42, help="ROS_DOMAIN_ID of the processes")
    ap.add_argument("--helper", type=Path, help="test/helpers/bridge_with_sim.py (default: found)")
    ap.add_argument("--dir", type=Path, help="keep the bags and logs here (default: a temp dir)")
    ap.add_argument("--quick", action="store_true", help="a short smoke run")
    ap.add_argument("--json", type=Path, help="write every figure to this file")
    args = ap.parse_args(argv)
    if args.quick:
        args.repeats, args.writer_messages = 1, 50_000
        args.dds_rates, args.dds_seconds = "5000,0", 2.0
        args.suite_seconds, args.warmup = 4.0, 2.0
    parts = {p.strip() for p in args.parts.split(",") if p.strip()}
    unknown = parts - {"writer", "dds", "suite"}
    if unknown:
        ap.error(f"unknown parts: {', '.join(sorted(unknown))}")
    helper = find_helper(args.helper) if "suite" in parts else None
    load = os.getloadavg()
    print(
        f"bench.recorder: Python {sys.version.split()[0]}, {os.cpu_count()} CPUs, load average "
        f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f}, {time.strftime('%Y-%m-%d %H:%M')}"
    )
    results: dict[str, Any] = {"load_average_start": load, "args": {
        k: str(v) for k, v in vars(args).items()}}  # fmt: skip
    ok = True
    with tempfile.TemporaryDirectory(prefix="hexa_bench_recorder_") as tmpdir:
        tmp = args.dir if args.dir is not None else Path(tmpdir)
        tmp.mkdir(parents=True, exist_ok=True)
        if "writer" in parts:
            results["writer"] = bench_writer(args.writer_messages, args.repeats, tmp)
            for name in ("JointState", "CanFrame", "suite mix"):
                # the best repeat, as every benchmark here (docs/performance.md): noise only slows
                got = results["writer"][name]["rates"]["McapBagWriter zstd"]["max"]
                if got < GOAL_MSGS_PER_S:
                    ok = False
                    print(f"GOAL MISSED: {name}: best {got:,.0f} msgs/s < {GOAL_MSGS_PER_S:,.0f}")
        if "dds" in parts:
            rates = [float(r) for r in args.dds_rates.split(",") if r.strip()]
            results["dds"] = bench_dds(rates, args.dds_seconds, args.repeats, args.domain_id, tmp)
        if "suite" in parts:
            assert helper is not None
            results["suite"] = bench_suite(
                helper,
                args.suite_seconds,
                args.warmup,
                args.repeats,
                args.domain_id,
                tmp,
                enable=not args.no_enable,
            )
    load = os.getloadavg()
    results["load_average_end"] = load
    print(f"load average at the end: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    if args.json:
        write_json(args.json, results)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
