"""``johnnie-bench`` (also ``python -m bench``): the bench's command line.

Every subcommand returns an exit code: 0 success, 1 a check failed (a budget, a deadline, a run that fell),
2 bad input (a file, a spec, an option) — reported as one line on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from canbus.codec import CodecError
from canbus.matrix import CommunicationMatrix, MatrixError
from canbus.transport import TransportError, TransportSpec, default_spec, open_bus

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2
INPUT_ERRORS: tuple[type[BaseException], ...] = (
    TransportError,
    MatrixError,
    CodecError,
    FileNotFoundError,
    IsADirectoryError,
    PermissionError,
)


class UsageError(Exception):
    """An option value that cannot be used (exit 2)."""


def _demo_bus(args: argparse.Namespace) -> int:
    from bench.runner.demo_bus import run_demo

    spec = str(TransportSpec.parse(args.transport or default_spec(len(CommunicationMatrix.load().buses))))
    print(f"demo-bus: host and board processes on {spec} for {args.duration:g} s at {args.rate:g} setpoints/s")
    result = run_demo(spec, args.duration, args.rate)
    print(
        f"  sent {result.sent}, answered {result.received}, "
        f"lost {result.lost} ({result.lost / max(result.sent, 1):.2%})"
    )
    print(
        f"  {result.frames_per_s:,.0f} frames/s on the bus, round trip p50 {result.rtt_us_p50:.0f} µs, "
        f"p99 {result.rtt_us_p99:.0f} µs, decode errors {result.decode_errors}"
    )
    return EXIT_OK if result.lost == 0 and result.decode_errors == 0 else EXIT_FAILED


def _analyze(args: argparse.Namespace) -> int:
    from canbus.bus_load import bus_utilisation, matrix_load, response_times, untimed_messages

    errors_for = _error_models(args)  # bad values are exit 2 before any file is read
    # anyone's DBC: Vector's Baudrate and GenMsgCycleTime suffice, the bench's own attributes are optional
    matrix = CommunicationMatrix.load(args.dbc or None, bench=False)
    problems = []
    if matrix.host_cycle_ns is not None:
        print(f"host cycle {matrix.host_cycle_ns / 1e6:g} ms; frame lengths: Davis et al. 2007 worst case")
        print(f"{'bus':6} {'bit/s':>9} {'peak bits/cycle':>16} {'peak load':>10} {'+events':>8} {'utilisation':>12}")
        for load in matrix_load(matrix, skip_untimed=True):
            print(
                f"{load.bus:6} {load.bitrate:>9} {load.peak_cycle_bits:>16} {load.peak_cycle_load:>10.1%} "
                f"{load.peak_with_events_load:>8.1%} {load.utilisation:>12.1%}"
            )
            if load.peak_cycle_load > args.max_load / 100:
                problems.append(f"{load.bus}: peak load {load.peak_cycle_load:.1%} exceeds {args.max_load:g} %")
    else:
        print("no HostCycleTime: no load per host cycle (--max-load not checked), utilisation only; frame lengths:")
        print("Davis et al. 2007 worst case")
        print(f"{'bus':6} {'bit/s':>9} {'utilisation':>12}")
        for bus in matrix.buses.values():
            print(f"{bus.name:6} {bus.bitrate:>9} {bus_utilisation(bus, skip_untimed=True):>12.1%}")
    for bus in matrix.buses.values():
        if untimed := untimed_messages(bus):
            print(
                f"{bus.name}: not analysed, no GenMsgCycleTime or GenMsgDelayTime (the bounds assume they are never "
                f"sent): {', '.join(untimed)}"
            )
    method = "original q = 0 analysis (optimistic)" if args.original else "revised analysis, every instance q"
    print(f"\nworst-case response times ({method}; deadline = period; jitter {args.jitter_us:g} µs)")
    print(_describe_errors(args, matrix))
    print(f"{'bus':6} {'message':28} {'R [µs]':>9} {'D [µs]':>9} {'busy [µs]':>10} {'q':>3}")
    for bus in matrix.buses.values():
        results = response_times(
            bus, round(args.jitter_us * 1000), original=args.original, errors=errors_for(bus), skip_untimed=True
        )
        shown = results if args.all else [max(results, key=_deadline_share)] if results else []
        for r in shown:
            response = f"{r.response_ns / 1e3:9.1f}" if r.response_ns is not None else "unbounded"
            busy = f"{r.busy_period_ns / 1e3:10.1f}" if r.busy_period_ns is not None else "unbounded"
            print(f"{bus.name:6} {r.name:28} {response:>9} {r.deadline_ns / 1e3:9.1f} {busy:>10} {r.instances:>3}")
        for r in results:
            if r.busy_period_ns is None:
                problems.append(f"{bus.name} {r.name} can miss its deadline: its busy period never ends")
            elif not r.schedulable:
                problems.append(f"{bus.name} {r.name} can miss its deadline")
    for problem in problems:
        print(problem, file=sys.stderr)
    return EXIT_FAILED if problems else EXIT_OK


def _error_models(args: argparse.Namespace):
    """The error model per bus from --error-interval-ms / --error-rate / --error-burst (None: error-free)."""
    from canbus.response_time import ErrorModel

    burst = 0
    if args.error_burst is not None:
        if args.error_interval_ms is None and args.error_rate is None:
            raise UsageError("--error-burst needs --error-interval-ms or --error-rate (one error every T after it)")
        burst = _parse_number("--error-burst", args.error_burst, int, minimum=0)
    if args.error_interval_ms is not None and args.error_rate is not None:
        raise UsageError("--error-interval-ms and --error-rate are two error models: give one")
    if args.error_interval_ms is not None:
        interval_ms = _parse_number("--error-interval-ms", args.error_interval_ms, float, minimum=0, strict=True)
        interval_ns = round(interval_ms * 1e6)
        if interval_ns < 1:
            raise UsageError(f"--error-interval-ms {args.error_interval_ms}: shorter than 1 ns")
        model = ErrorModel(burst, interval_ns)
        return lambda bus: model
    if args.error_rate is not None:
        ber = _parse_number("--error-rate", args.error_rate, float, minimum=0, strict=True)
        if ber >= 1:
            raise UsageError(f"--error-rate {args.error_rate}: a bit error rate is a probability per bit, < 1")
        return lambda bus: dataclasses.replace(ErrorModel.from_bit_error_rate(ber, bus.bitrate), burst=burst)
    return lambda bus: None


def _describe_errors(args: argparse.Namespace, matrix: CommunicationMatrix) -> str:
    """The error model the analysis used, in words (printed above the response times)."""
    if args.error_interval_ms is None and args.error_rate is None:
        return "errors: none (an error-free bus; --error-interval-ms or --error-rate to add them)"
    from canbus.response_time import ErrorModel

    burst = int(args.error_burst or 0)
    first = f"a burst of {burst} error(s) at once, then " if burst else ""
    cost = "        each error costs 31 bit times + the longest frame at or above the message's priority (Tindell &"
    cost += " Burns 1994, E(t) in the busy period and the queuing delay)"
    if args.error_interval_ms is not None:
        every = f"{float(args.error_interval_ms):g} ms"
        return (
            f"errors: {first}one every {every}, deterministic (at most {burst} + ceil(t / {every}) errors in any "
            f"window of length t)\n{cost}"
        )
    ber = float(args.error_rate)
    by_rate: dict[int, list[str]] = {}
    for bus in matrix.buses.values():
        by_rate.setdefault(bus.bitrate, []).append(bus.name)
    intervals = "; ".join(
        f"{ErrorModel.from_bit_error_rate(ber, rate).interval_ns / 1e3:g} µs on {', '.join(names)} ({rate} bit/s)"
        for rate, names in by_rate.items()
    )
    return (
        f"errors: bit error rate {ber:g} per bit: an EXPECTED rate, not a worst case (real errors also come in "
        f"bursts)\n        {first}one every T_error = 1 / (BER x bit rate) = {intervals}\n{cost}"
    )


def _parse_number(option: str, text: str, kind: type, minimum: float, strict: bool = False):
    """``text`` as ``kind`` (int or float), finite and ≥ ``minimum`` (> with ``strict``); UsageError otherwise."""
    try:
        value = kind(text)
    except ValueError:
        raise UsageError(f"{option} {text!r}: not {'an integer' if kind is int else 'a number'}") from None
    if not math.isfinite(value) or value < minimum or (strict and value == minimum):
        bound = f"> {minimum:g}" if strict else f">= {minimum:g}"
        raise UsageError(f"{option} {text!r}: must be a finite number {bound}")
    return value


def _deadline_share(result) -> float:
    return float("inf") if result.response_ns is None else result.response_ns / result.deadline_ns


def _run(args: argparse.Namespace) -> int:
    from bench.log.foxglove_live import LiveAddress
    from bench.runner import scenario as scenarios
    from bench.runner.run import DEFAULT_BOARDS_PER_PROCESS, BenchError, BenchRun, RunOptions
    from bench.runner.run_report import print_outcome, progress_bar

    boards = len(CommunicationMatrix.load().boards)
    if args.boards_per_process is not None and not 1 <= args.boards_per_process <= boards:
        raise UsageError(f"--boards-per-process {args.boards_per_process}: must be 1..{boards}")
    scenario = scenarios.load(args.scenario)
    if args.controller:  # the log's metadata names the controller that ran (the scenario text is the file's)
        scenario = dataclasses.replace(scenario, host=scenario.host | {"controller": args.controller})
    transport = str(TransportSpec.parse(args.transport or default_spec(len(CommunicationMatrix.load().buses))))
    out = args.out or Path("out") / f"{scenario.name}-{time.strftime('%Y%m%d-%H%M%S')}.mcap"
    out.parent.mkdir(parents=True, exist_ok=True)
    options = RunOptions(
        scenario,
        transport,
        out,
        args.clock or scenario.clock,
        args.duration,
        args.seed,
        args.boards_per_process or DEFAULT_BOARDS_PER_PROCESS,
        viewer=args.viewer,
        live=str(_live_address(LiveAddress, args.live)) if args.live is not None else None,
    )
    print(f"run {scenario.name}: {options.clock}, {options.duration:g} s, seed {options.run_seed}, on {transport}")
    if options.live is not None:
        address = LiveAddress.parse(options.live)
        where = "" if address.loopback else " (not loopback: reachable from other machines)"
        print(f"live view: ws://{address}{where} (Foxglove: Open connection, Foxglove WebSocket)")
    with progress_bar(f"run {scenario.name}", options.duration, enabled=not args.quiet) as on_progress:
        try:
            outcome = BenchRun(options, on_progress).execute()
        except BenchError as exc:
            print(f"johnnie-bench run: {exc}", file=sys.stderr)
            return EXIT_FAILED
    print_outcome(outcome, out)
    return EXIT_OK if outcome.passed else EXIT_FAILED


def _live_address(address_type: type, text: str) -> object:
    try:
        return address_type.parse(text)
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def _sweep(args: argparse.Namespace) -> int:
    from bench.experiments.batch_commands import sweep
    from bench.experiments.cluster import ClusterError

    try:
        return sweep(args)
    except ClusterError as exc:
        raise UsageError(str(exc)) from None


def _campaign(args: argparse.Namespace) -> int:
    from bench.experiments.batch_commands import campaign
    from bench.experiments.cluster import ClusterError

    try:
        return campaign(args)
    except ClusterError as exc:
        raise UsageError(str(exc)) from None


def _timing(args: argparse.Namespace) -> int:
    import dataclasses
    import json

    from bench.analysis.budgets import load_budgets, violations
    from bench.analysis.timing_analysis import analyse_log
    from bench.log.log_reader import BenchLogReader

    budgets = load_budgets(args.budget) if args.budget else {}
    report = analyse_log(BenchLogReader(args.log))
    failed = violations(report, budgets)
    if args.json:
        print(json.dumps({**dataclasses.asdict(report), "violations": failed}, indent=2))
    else:
        _print_timing(report)
        for line in failed:
            print(f"budget violated: {line}", file=sys.stderr)
        if args.budget and not failed:
            print(f"every budget of {args.budget} holds")
    return EXIT_FAILED if failed else EXIT_OK


def _print_timing(report) -> None:
    print(f"{report.duration_s:.3f} s of traffic")
    print(f"{'bus':6} {'frames':>8} {'mean':>7} {'peak':>7} {'mean wc':>8} {'peak wc':>8}")
    for bus, b in report.buses.items():
        print(
            f"{bus:6} {b.frames:>8} {b.mean_load:>7.1%} {b.peak_load:>7.1%} {b.mean_load_worst_case:>8.1%} "
            f"{b.peak_load_worst_case:>8.1%}"
        )
    print(f"{'message':30} {'cycle':>6} {'period':>8} {'jitter':>8} {'max gap':>8}  [ms]")
    for name, m in report.messages.items():
        print(f"{name:30} {m.cycle_ms:>6g} {m.period_ms:>8.3f} {m.jitter_ms:>8.3f} {m.max_gap_ms:>8.3f}")
    for label, p in (
        ("SYNC -> feedback", report.sync_to_feedback_us),
        ("sample -> setpoint", report.sample_to_setpoint_us),
        ("setpoint -> motor", report.setpoint_to_motor_us),
        ("host compute", report.host_compute_us),
    ):
        print(f"{label:20} p50 {p.p50:8.1f} µs  p99 {p.p99:8.1f} µs  max {p.max:8.1f} µs  (n={p.count})")
    print(
        f"host cycles {report.host_cycles}, deadline misses {report.deadline_misses}, "
        f"unknown frames {report.unknown_frames}, invalid frames {report.invalid_frames}"
    )
    if report.retransmissions:
        head = f"{'sent again (error frames)':30} {'count':>6} {'bus time':>10} {'frames':>7} {'extra latency':>22}"
        print(f"{head}  by error")
        for name, r in report.retransmissions.items():
            kinds = ", ".join(f"{kind} {n}" for kind, n in sorted(r.kinds.items()))
            extra = f"{r.mean_extra_latency_us:.0f} / {r.max_extra_latency_us:.0f} µs"
            print(f"{name:30} {r.error_frames:>6} {r.lost_us:>7.0f} µs {r.frames:>7} {extra:>22}  {kinds}")
        print("  (bus time: the broken attempts and their error frames; extra latency: mean / max per frame)")
    for node, entered in report.node_states.items():
        print(f"{node}: " + ", ".join(f"{state} entered {n}x" for state, n in entered.items()))


def _board(args: argparse.Namespace) -> int:
    from firmware_emulator import board_process

    boards = CommunicationMatrix.load().boards
    names = [a for i, a in enumerate(args.rest) if not a.startswith("-") and (i == 0 or args.rest[i - 1] == "--board")]
    for name in names:
        if name not in boards:
            raise UsageError(f"unknown board {name!r}; the boards are {', '.join(boards)}")
    return board_process.main(args.rest)


def _recover(args: argparse.Namespace) -> int:
    from bench.log.recover import recover

    result = recover(args.log, args.out)
    seconds = result.last_log_time_ns / 1e9
    state = "complete (nothing was lost)" if result.complete else "truncated; salvaged up to the last flush"
    print(
        f"{args.log}: {state}: {result.messages} messages on {result.channels} channels up to "
        f"{seconds:.3f} s, {result.attachments} attachments -> {args.out}"
    )
    return EXIT_OK


def _render(args: argparse.Namespace) -> int:
    import os
    import tempfile

    os.environ.setdefault("MUJOCO_GL", "egl")
    from bench.log.log_reader import BenchLogReader
    from bench.plant.render import render_trajectory
    from bench.plant.trajectory import Trajectory

    if args.out.suffix not in (".mp4", ".gif", ".png"):
        raise UsageError(f"{args.out}: the format comes from the suffix: .mp4 or .gif (video), .png (a picture)")
    log = BenchLogReader(args.log)
    trajectory = Trajectory()
    for message in log.messages(["/ground_truth"]):
        trajectory.append(message.log_time_ns, message.data["qpos"])
    if not len(trajectory):
        print(f"{args.log}: no ground truth to render", file=sys.stderr)
        return EXIT_FAILED
    model = log.attachments().get("johnnie.xml")
    with tempfile.TemporaryDirectory() as tmp:
        model_path = Path(tmp) / "johnnie.xml"
        if model is not None:  # the model the run used, from the log itself
            model_path.write_bytes(model)
        else:
            from bench.runner.run import MODEL_PATH as model_path
        frames = render_trajectory(
            trajectory,
            args.out,
            fps=args.fps,
            width=args.width,
            height=args.height,
            camera=args.camera,
            model_path=model_path,
            at_s=args.at,
        )
    print(f"wrote {args.out}: {frames} frames at {args.fps:g} fps ({len(trajectory)} states in the log)")
    return EXIT_OK


def _replay(args: argparse.Namespace) -> int:
    from bench.log.log_reader import BenchLogReader
    from bench.replay.bus_replay import ReplayError

    if [args.bus, args.into, args.live].count(None) != 2:
        raise UsageError(
            "give either --bus SPEC (onto buses), --into host (into a fresh host controller) or --live (to Foxglove)"
        )
    try:
        log = BenchLogReader(args.log)
        if args.live is not None:
            return _replay_live(args, log)
        return _replay_into_host(args, log) if args.into else _replay_onto_buses(args, log)
    except ReplayError as exc:
        raise UsageError(str(exc)) from None


def _replay_onto_buses(args: argparse.Namespace, log) -> int:
    from bench.replay.bus_replay import ReplayOptions, logged_deliveries, parse_ids, replay_to_buses

    spec = TransportSpec.parse(args.bus)
    ids = parse_ids(args.ids) if args.ids else ()
    matrix = log.matrix()
    names = tuple(b.strip() for b in args.buses.split(",")) if args.buses else tuple(matrix.buses)
    unknown = [b for b in names if b not in matrix.buses]
    if unknown:
        raise UsageError(f"--buses: no bus {', '.join(unknown)} in {args.log} (its buses: {', '.join(matrix.buses)})")
    options = ReplayOptions(args.rate, args.loop, None, args.start, args.end, ids, names)
    buses = {}
    try:
        for name in names:
            buses[name] = open_bus(spec, matrix.buses[name].index, node="replay")
        print(f"replay {args.log} onto {spec} at rate {args.rate:g}" + (" (loop; Ctrl-C stops)" if args.loop else ""))
        stats = replay_to_buses(logged_deliveries(log, names), buses, options)
    finally:
        for bus in buses.values():
            bus.shutdown()
    p50, p99, worst = stats.error_percentiles()
    sent = ", ".join(f"{bus} {n}" for bus, n in stats.sent.items()) or "nothing"
    print(f"  sent {sum(stats.sent.values())} frames ({sent}) in {stats.wall_s:.2f} s, {stats.passes} pass(es)")
    print(f"  send-time error p50 {p50:.0f} µs, p99 {p99:.0f} µs, max {worst:.0f} µs ({stats.scheduling} scheduling)")
    if stats.steal_share is not None:
        print(f"  meanwhile the hypervisor took {stats.steal_share:.1%} of this machine's CPU (steal)")
    return EXIT_OK


def _replay_live(args: argparse.Namespace, log) -> int:
    from bench.log.foxglove_live import LiveAddress
    from bench.replay.live_replay import replay_live

    address = _live_address(LiveAddress, args.live)
    where = "" if address.loopback else " (not loopback: reachable from other machines)"

    def ready(view) -> None:
        print(f"replay {args.log} at rate {args.rate:g}: ws://{address.host}:{view.port}{where}", flush=True)
        print("  waiting for a Foxglove client (Open connection, Foxglove WebSocket) to subscribe", flush=True)

    stats = replay_live(
        log, address, rate=args.rate, start_s=args.start, end_s=args.end, loop=args.loop, on_ready=ready
    )
    span = f"{stats.span_s:.2f} s of the log"
    print(f"  sent {stats.sent} records ({span}) in {stats.wall_s:.2f} s, {stats.passes} pass(es)")
    return EXIT_OK


def _replay_into_host(args: argparse.Namespace, log) -> int:
    from bench.replay.process_replay import replay_into_host

    result = replay_into_host(log, controller_name=args.controller, tolerance=args.tolerance)
    mode = f"within {args.tolerance:g}" if args.tolerance else "exact"
    print(f"replay {args.log} into a fresh host ({result.controller}): {result.compared} setpoint frames, {mode}")
    if result.identical:
        print("  every setpoint matches the log")
        return EXIT_OK
    print(f"  {sum(result.counts.values())} differences in {len(result.counts)} signals")
    for signal, count in sorted(result.counts.items(), key=lambda item: (result.first[item[0]][0].t_ns, item[0])):
        print(f"  {signal}: {count} differ; first {result.first[signal][0].describe()}")
    return EXIT_FAILED


def _export(args: argparse.Namespace) -> int:
    from bench.log.log_export import ExportError, export_log, file_format
    from bench.log.log_reader import BenchLogReader

    try:
        file_format(args.out)
        counts = export_log(BenchLogReader(args.log), args.out)
    except ExportError as exc:
        raise UsageError(str(exc)) from None
    per_bus = ", ".join(f"{bus} {n}" for bus, n in sorted(counts.frames.items()))
    errors = sum(counts.error_frames.values())
    with_errors = f", {errors} error frames" if errors else ""
    print(f"wrote {args.out}: {sum(counts.frames.values())} frames ({per_bus}){with_errors}")
    return EXIT_OK


def _import(args: argparse.Namespace) -> int:
    from bench.log.log_export import ExportError, import_log, parse_bus_map

    matrix = CommunicationMatrix.load()
    try:
        bus_map = parse_bus_map(args.bus_map, matrix) if args.bus_map else None
        counts = import_log(args.file, args.out, bus_map, matrix)
    except ExportError as exc:
        raise UsageError(str(exc)) from None
    per_bus = ", ".join(f"{bus} {n}" for bus, n in sorted(counts.frames.items()))
    skipped = f", {counts.skipped} error/remote frames skipped" if counts.skipped else ""
    print(f"wrote {args.out}: {sum(counts.frames.values())} frames ({per_bus}){skipped}")
    return EXIT_OK


def _report(args: argparse.Namespace) -> int:
    from bench.analysis.report import write_report
    from bench.log.log_reader import BenchLogReader

    log = BenchLogReader(args.log)
    if args.out.exists() and not args.out.is_dir():
        raise UsageError(f"{args.out}: not a directory")
    report = write_report(log, args.out)
    print(f"wrote {report.index} with {len(report.plots)} plots")
    for missing in report.missing:
        print(f"  {missing}: not in this log")
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    from bench.experiments.batch_commands import add_cluster_options

    parser = argparse.ArgumentParser(prog="johnnie-bench", description="HIL test bench for the biped Johnnie")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    demo = sub.add_parser("demo-bus", help="two processes exchange DBC frames: frames/s and loss")
    demo.add_argument("--transport", help="transport spec (default: socketcan:vcan* if present, else udp)")
    demo.add_argument("--duration", type=_positive_float, default=3.0, help="seconds (default 3)")
    demo.add_argument("--rate", type=_positive_float, default=1000.0, help="setpoints per second (default 1000)")
    demo.set_defaults(handler=_demo_bus)

    run = sub.add_parser("run", help="run the whole robot for a scenario and log it to MCAP")
    run.add_argument("scenario", nargs="?", default="walk", help="a shipped scenario name or a TOML file (walk)")
    run.add_argument("--transport", help="transport spec (default: socketcan:vcan* if present, else udp)")
    run.add_argument("--clock", choices=("lockstep", "realtime"), help="default: the scenario's (lockstep)")
    run.add_argument("--duration", type=_positive_float, help="simulated seconds (default: the scenario's)")
    run.add_argument("--seed", type=int, help="noise seed (default: the scenario's)")
    run.add_argument(
        "--controller",
        choices=("hold", "impedance", "computed-torque"),
        help="host control law (default: the scenario's [host] controller; walking scenarios: impedance)",
    )
    run.add_argument("--out", type=Path, help="MCAP log (default: out/<scenario>-<time>.mcap)")
    run.add_argument(
        "--boards-per-process",
        type=int,
        help="boards hosted by one process (default: all 8 in one; 1: a process per board)",
    )
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.add_argument("--viewer", action="store_true", help="a live MuJoCo viewer window on the plant (desktop)")
    run.add_argument(
        "--live",
        nargs="?",
        const="127.0.0.1:8765",  # bench.log.foxglove_live's default: loopback only
        metavar="HOST:PORT",
        help="serve the log's channels to Foxglove (WebSocket) while running; default 127.0.0.1:8765",
    )
    run.set_defaults(handler=_run)

    cmp = sub.add_parser("campaign", help="fault scenarios (runs x seeds) in parallel: survived / safe stop / fell")
    cmp.add_argument("file", type=Path, help="campaign TOML (e.g. bench/experiments/campaigns/smoke.toml)")
    cmp.add_argument("--out", type=Path, help="directory for the runs' scenarios and logs (out/campaign-<time>)")
    add_cluster_options(cmp, "runs")
    cmp.add_argument("--resume", action="store_true", help="skip runs whose logs in --out already read back complete")
    cmp.add_argument(
        "--cpus-per-run", type=_positive_float, help="Ray: CPUs a run reserves (default: one per process of the run)"
    )
    cmp.set_defaults(handler=_campaign)

    swp = sub.add_parser("sweep", help="highest stable walking speed per controller as the loop's delays change")
    swp.add_argument("file", type=Path, nargs="?", help="sweep TOML (default: bench/experiments/sweeps/paper.toml)")
    swp.add_argument("--out", type=Path, help="directory for sweep.json and sweep.png (out/sweep-<time>)")
    add_cluster_options(swp, "trials")
    swp.set_defaults(handler=_sweep)

    tim = sub.add_parser("timing", help="bus load, periods, latencies and host timing of a log; check budgets")
    tim.add_argument("log", type=Path)
    tim.add_argument("--budget", type=Path, help="budgets TOML (e.g. budgets.toml); exit 1 if one is violated")
    tim.add_argument("--json", action="store_true", help="machine-readable output")
    tim.set_defaults(handler=_timing)

    brd = sub.add_parser(
        "board",
        help="run emulated boards alone on a bus (beside real hardware): johnnie-bench board NAME --bus SPEC",
        add_help=False,
    )
    brd.add_argument("rest", nargs=argparse.REMAINDER, help="NAME... --bus SPEC (see johnnie-bench board --help)")
    brd.set_defaults(handler=_board)

    rec = sub.add_parser("recover", help="salvage the MCAP log of a bench that was killed")
    rec.add_argument("log", type=Path, help="the broken log")
    rec.add_argument("-o", "--out", type=Path, required=True, help="the repaired log to write")
    rec.set_defaults(handler=_recover)

    ren = sub.add_parser("render", help="render a log's ground truth to MP4 or GIF (offscreen, no GPU)")
    ren.add_argument("log", type=Path)
    ren.add_argument("-o", "--out", type=Path, required=True, help="walk.mp4, walk.gif, or walk.png (one picture)")
    ren.add_argument("--fps", type=_positive_float, default=30.0)
    ren.add_argument("--width", type=int, default=640)
    ren.add_argument("--height", type=int, default=480)
    ren.add_argument("--camera", choices=("side", "front"), default="side")
    ren.add_argument("--at", type=float, help=".png: seconds from the log's start (default: its middle)")
    ren.set_defaults(handler=_render)

    analyze = sub.add_parser("analyze", help="static bus load and worst-case response times (Davis et al. 2007)")
    analyze.add_argument("dbc", nargs="*", help="DBC files, one per bus (default: the shipped dbc/)")
    analyze.add_argument("--max-load", type=_positive_float, default=70.0, help="peak load limit in %% (70)")
    analyze.add_argument("--jitter-us", type=float, default=0.0, help="queuing jitter of every message [µs]")
    analyze.add_argument("--original", action="store_true", help="Tindell's q = 0 analysis, for comparison")
    analyze.add_argument("--all", action="store_true", help="every message, not only the tightest per bus")
    analyze.add_argument(
        "--error-interval-ms",
        metavar="T",
        help="errors on the wire (Tindell & Burns 1994): one every T ms, deterministic (with --error-burst N: N at "
        "once first)",
    )
    analyze.add_argument("--error-burst", metavar="N", help="N errors at once before the periodic ones (0)")
    analyze.add_argument(
        "--error-rate",
        metavar="BER",
        help="bit error rate per bit: one error every 1/(BER x bit rate); an expected rate, not a worst case",
    )
    analyze.set_defaults(handler=_analyze)

    rep = sub.add_parser("replay", help="put a log's frames back on buses (--bus), or into a fresh host (--into host)")
    rep.add_argument("log", type=Path)
    rep.add_argument("--bus", help="transport spec: logical bus i is opened as bus i of the spec")
    rep.add_argument("--into", choices=("host",), help="feed the received frames to a fresh host, compare setpoints")
    rep.add_argument(
        "--live",
        nargs="?",
        const="127.0.0.1:8765",
        metavar="HOST:PORT",
        help="stream every channel to Foxglove (WebSocket) at the recorded rate; default 127.0.0.1:8765",
    )
    rep.add_argument("--rate", type=_positive_float, default=1.0, help="speed factor of the log's timing (1)")
    rep.add_argument("--loop", action="store_true", help="repeat until interrupted")
    rep.add_argument("--start", type=float, default=0.0, help="seconds from the log's first frame (--live: record) (0)")
    rep.add_argument("--end", type=float, help="seconds from the log's first frame (default: the end)")
    rep.add_argument("--ids", help="identifiers and ranges to send, e.g. 0x180-0x1FF,0x080")
    rep.add_argument("--buses", help="buses to send, e.g. can0,can1 (default: all)")
    rep.add_argument("--controller", help="--into host: controller (default: the log's scenario's)")
    rep.add_argument("--tolerance", type=_positive_float, help="--into host: compare signals within this")
    rep.set_defaults(handler=_replay)

    exp = sub.add_parser("export", help="a log's frames to candump .log, ASC or BLF (python-can's writers)")
    exp.add_argument("log", type=Path)
    exp.add_argument("-o", "--out", type=Path, required=True, help="OUT.log, OUT.asc or OUT.blf")
    exp.set_defaults(handler=_export)

    imp = sub.add_parser("import", help="a candump .log, ASC or BLF file to a bench log (frames + decoded signals)")
    imp.add_argument("file", type=Path, help="FILE.log, FILE.asc or FILE.blf")
    imp.add_argument("-o", "--out", type=Path, required=True, help="the bench log to write (.mcap)")
    imp.add_argument("--bus-map", help="file channel to bus, e.g. 0=can0,vcan1=can1 (default: by channel number)")
    imp.set_defaults(handler=_import)

    rpt = sub.add_parser("report", help="an HTML page with plots (COG/ZMP, joints, ankle torques, load, latency)")
    rpt.add_argument("log", type=Path)
    rpt.add_argument("-o", "--out", type=Path, required=True, help="directory for index.html and the PNGs")
    rpt.set_defaults(handler=_report)

    lay = sub.add_parser("foxglove-layout", help="the Foxglove layout for the bench's logs (docs/foxglove-layout.json)")
    lay.add_argument("-o", "--out", type=Path, help="write it here (default: print it)")
    lay.set_defaults(handler=_foxglove_layout)
    return parser


def _foxglove_layout(args: argparse.Namespace) -> int:
    """The shipped layout, also for an installed wheel (which has no docs/ directory)."""
    from bench.log.foxglove_layout import layout_text

    if args.out is None:
        sys.stdout.write(layout_text())
    else:
        args.out.write_text(layout_text())
    return EXIT_OK


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be > 0")
    return value


def _input_errors() -> tuple[type[BaseException], ...]:
    from bench.log.log_reader import LogReadError
    from bench.toml_config import ConfigError

    return (*INPUT_ERRORS, UsageError, ConfigError, LogReadError)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra and args.command != "board":
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    if args.command == "board":  # its options belong to the board process's own parser
        args.rest = extra + args.rest
    handler: Callable[[argparse.Namespace], int] = args.handler
    try:
        return handler(args)
    except _input_errors() as exc:
        print(f"johnnie-bench {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"johnnie-bench {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
