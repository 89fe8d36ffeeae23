"""An HTML report of a bench log: plots (PNG, matplotlib) and the timing table, one page ``DIR/index.html``.

* COG and ZMP: the plant's centre of mass (ground projection) and ZMP from ``/ground_truth``, over time and in
  the ground plane with the support polygon (convex hull of the l_x × l_y sole plates in contact, eq. 4, at the
  sole sites of the attached model). The log does not carry the host's references, so they are not drawn.
* joint tracking: setpoint vs feedback position per joint (SETPOINT_*/FEEDBACK_* frames, decoded by the bench's
  codec as the logger decodes them);
* ankle torques T_x, T_y of the foot F/T sensors against their eq. 4 limits ±0.5·F_z·l_y and ±0.5·F_z·l_x;
* bus load over time per bus (exact bits of each frame, summed per window);
* latency histograms: queued → received of every frame, per bus;
* the timing table of :func:`bench.analysis.timing_analysis.analyse_log`.
"""

from __future__ import annotations

import html
import math
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import mujoco
import numpy as np
from scipy.spatial import ConvexHull

from bench.analysis.timing_analysis import HOST_TOPIC, TimingReport, analyse_log
from bench.log.log_reader import BenchLogReader, LogMessage, LogRecords
from bench.log.logged_frames import LoggedFrames, frame_topics, frames_of
from canbus.codec import BusCodec
from canbus.frame_length_bulk import exact_bits_many
from canbus.matrix import CommunicationMatrix
from host_controller.contact_limits import FootContact

LOAD_WINDOW_NS = 10_000_000
TRUTH_TOPIC = "/ground_truth"
REFERENCE_TOPIC = "/host/reference"
SIDES = ("l", "r")
POLYGON_SNAPSHOTS = 5
POLYGONS_PER_WINDOW = 12  # support polygons drawn per ground-plane window (the instants spread over the run)
GROUND_WINDOW_M = 1.2  # x extent of a ground-plane window: about two of the walk's 0.55 m steps
GROUND_WINDOWS = 4  # at most, from the start to the end of the walk
GROUND_HALF_WIDTH_M = 0.25  # y extent of a window: both soles (hips ±0.086 m, soles 0.12 m wide) and some room


@dataclass
class Report:
    """What :func:`write_report` wrote: the page, its plots, and the sections left out for lack of data."""

    index: Path
    plots: list[Path] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)


def write_report(log: BenchLogReader, out_dir: Path) -> Report:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    matrix = log.matrix()
    report = Report(out_dir / "index.html")
    sections: list[tuple[str, str]] = []
    frame_channels = frame_topics(log)
    wanted = [t for t in (*frame_channels, TRUTH_TOPIC, REFERENCE_TOPIC, HOST_TOPIC) if t in log.topics]
    found = log.read(wanted, columns=frame_channels)  # one pass over the log, only the channels drawn
    frames = frames_of(found)
    truth, reference = _messages(found, TRUTH_TOPIC), _messages(found, REFERENCE_TOPIC)
    codecs = {name: BusCodec(bus) for name, bus in matrix.buses.items()}
    plots = (
        ("COG and ZMP", "cog_zmp.png", lambda p: _cog_zmp(log, truth, reference, p)),
        ("Joint tracking", "joints.png", lambda p: _joints(frames, codecs, matrix, p)),
        ("Ankle torques and their eq. 4 limits", "ankle_torques.png", lambda p: _ankle_torques(frames, codecs, p)),
        ("Bus load", "bus_load.png", lambda p: _bus_load(frames, matrix, p)),
        ("Frame latency (queued → received)", "latency.png", lambda p: _latency(frames, p)),
    )
    for title, name, draw in plots:
        path = out_dir / name
        if draw(path):
            report.plots.append(path)
            sections.append((title, f'<img src="{name}" alt="{html.escape(title)}">'))
        else:
            report.missing.append(title)
            sections.append((title, "<p>not in this log</p>"))
    host = found.of([HOST_TOPIC]).records  # the frames and host records already read and checked
    sections.append(("Timing", _timing_table(analyse_log(log, matrix, frames=frames, host=host))))
    report.index.write_text(_page(log, sections))
    return report


# --- plots ----------------------------------------------------------------------------------------------------
def _save(fig, path: Path) -> bool:
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return True


def _cog_zmp(log: BenchLogReader, truth: list, reference: list, path: Path) -> bool:
    """Ground-truth COG and ZMP against the host's references (``/host/reference``, where the controller has
    them) over time, and on the ground plane with the support polygons: a walk is metres long and a few
    centimetres wide, so the ground plane is drawn in windows of ``GROUND_WINDOW_M`` along x (about two steps)
    at equal aspect, up to ``GROUND_WINDOWS`` of them spread over the distance walked (:func:`ground_windows`)."""
    if not truth:
        return False
    t = np.array([m.log_time_ns for m in truth]) / 1e9
    com = np.array([m.data["com"][:2] for m in truth])
    zmp = np.array([[np.nan if v is None else v for v in m.data["zmp"][:2]] for m in truth], dtype=float)
    centres = ground_windows(float(com[:, 0].min()), float(com[:, 0].max()))
    fig = plt.figure(figsize=(12, 8))
    grid = fig.add_gridspec(2, len(centres), height_ratios=(1.2, 1))
    ax_t = fig.add_subplot(grid[0, :])
    windows = [fig.add_subplot(grid[1, k]) for k in range(len(centres))]
    for k, axis in enumerate("xy"):
        ax_t.plot(t, com[:, k], label=f"COG {axis}")
        ax_t.plot(t, zmp[:, k], "--", label=f"ZMP {axis}")
    if reference:
        t_ref = np.array([m.log_time_ns for m in reference]) / 1e9
        cog_ref = np.array([m.data["cog"][:2] for m in reference])
        zmp_ref = np.array([m.data["zmp"] for m in reference])
        for k, axis in enumerate("xy"):
            ax_t.plot(t_ref, cog_ref[:, k], ":", color="black", linewidth=0.8, label=f"COG {axis} reference")
            ax_t.plot(t_ref, zmp_ref[:, k], ":", color="grey", linewidth=0.8, label=f"ZMP {axis} reference")
        for ax in windows:
            ax.plot(cog_ref[:, 0], cog_ref[:, 1], ":", color="black", label="COG reference")
            ax.plot(zmp_ref[:, 0], zmp_ref[:, 1], ":", color="grey", label="ZMP reference")
    ax_t.set(xlabel="t [s]", ylabel="[m]", title="COG (ground projection) and ZMP: ground truth and references")
    ax_t.legend(fontsize=8, ncol=2)
    polygons = _support_polygons(log, truth, max(POLYGON_SNAPSHOTS, POLYGONS_PER_WINDOW * len(centres)))
    for ax, centre in zip(windows, centres, strict=True):
        for polygon in polygons:
            ax.fill(polygon[:, 0], polygon[:, 1], alpha=0.08, color="tab:green", edgecolor="tab:green")
        ax.plot(com[:, 0], com[:, 1], label="COG")
        ax.plot(zmp[:, 0], zmp[:, 1], ".", markersize=2, label="ZMP")
        lo, hi = centre - GROUND_WINDOW_M / 2, centre + GROUND_WINDOW_M / 2
        ax.set_xlim(lo, hi)
        ax.set_ylim(-GROUND_HALF_WIDTH_M, GROUND_HALF_WIDTH_M)
        ax.set_aspect("equal", adjustable="box")
        ax.set(xlabel="x [m]", title=f"ground plane, x {lo:.2f} to {hi:.2f} m")
    windows[0].set_ylabel("y [m]")
    windows[0].legend(fontsize=7)
    fig.tight_layout()  # twice (again in _save): the equal-aspect windows settle only in the second pass
    return _save(fig, path)


def ground_windows(x_min: float, x_max: float) -> list[float]:
    """Centres [m] of the ground-plane windows for COG x from ``x_min`` to ``x_max``: one over the middle of a
    short path, else up to ``GROUND_WINDOWS`` of ``GROUND_WINDOW_M``, the first at the start, the last at the end."""
    span = x_max - x_min
    if span <= GROUND_WINDOW_M:
        return [(x_min + x_max) / 2]
    n = min(GROUND_WINDOWS, math.ceil(span / GROUND_WINDOW_M))
    return np.linspace(x_min + GROUND_WINDOW_M / 2, x_max - GROUND_WINDOW_M / 2, n).tolist()


def _support_polygons(log: BenchLogReader, truth: list, count: int = POLYGON_SNAPSHOTS) -> list[np.ndarray]:
    """Support polygons at ``count`` instants spread over the run: hull of the sole plates in contact, placed by
    the attached model."""
    model_xml = log.attachments().get("johnnie.xml")
    if model_xml is None:
        return []
    with tempfile.TemporaryDirectory() as tmp:
        model_path = Path(tmp) / "johnnie.xml"
        model_path.write_bytes(model_xml)
        model = mujoco.MjModel.from_xml_path(str(model_path))
    data = mujoco.MjData(model)
    foot = FootContact()
    corners = np.array([[sx * foot.length_x / 2, sy * foot.width_y / 2, 0] for sx in (-1, 1) for sy in (-1, 1)])
    polygons = []
    for m in (truth[i] for i in np.unique(np.linspace(0, len(truth) - 1, count).astype(int))):
        data.qpos[:] = m.data["qpos"]
        mujoco.mj_kinematics(model, data)
        points = []
        for side in SIDES:
            if m.data["feet"][side]["in_contact"]:
                site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"sole_{side}")
                rotation = data.site_xmat[site].reshape(3, 3)
                points += list((data.site_xpos[site] + corners @ rotation.T)[:, :2])
        if len(points) >= 3:
            points = np.array(points)
            polygons.append(points[ConvexHull(points).vertices])
    return polygons


def _messages(found: LogRecords, topic: str) -> list[LogMessage]:
    """The records of ``topic`` as messages (log time, record)."""
    records = found.of([topic])
    times = records.log_time_ns.tolist()
    return [LogMessage(topic, t, t, r) for t, r in zip(times, records.records, strict=True)]


def _names(codec: BusCodec) -> set[str]:
    return {m.name for m in codec.bus.db.messages}


def _joints(frames: LoggedFrames, codecs: dict[str, BusCodec], matrix: CommunicationMatrix, path: Path) -> bool:
    joints = list(matrix.joints.values())
    series = {
        (joint.name, message): frames.signals(codecs[joint.bus], message, ["position"])
        for joint in joints
        for message in (joint.setpoint, joint.feedback)
    }
    if not any(len(series[j.name, j.feedback][0]) for j in joints):
        return False
    columns = 4
    fig, axes = plt.subplots(-(-len(joints) // columns), columns, figsize=(14, 2.2 * -(-len(joints) // columns)))
    for ax, joint in zip(axes.flat, joints, strict=False):
        for message, style in ((joint.setpoint, "-"), (joint.feedback, "--")):
            t, values = series[joint.name, message]
            if len(t):
                ax.plot(t / 1e9, values["position"], style, label=message.split("_")[0].lower())
        ax.set_title(joint.name, fontsize=9)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[len(joints) :]:
        ax.axis("off")
    next(ax for ax in axes.flat if ax.get_lines()).legend(fontsize=7)  # the first joint with frames
    fig.suptitle("joint position [rad]: setpoint vs feedback over t [s]")
    return _save(fig, path)


def _ankle_torques(frames: LoggedFrames, codecs: dict[str, BusCodec], path: Path) -> bool:
    foot = FootContact()
    series = {}
    for side in SIDES:
        forces_name, torques_name = f"FT_FORCES_{side.upper()}", f"FT_TORQUES_{side.upper()}"
        bus = next((b for b, c in codecs.items() if {forces_name, torques_name} <= _names(c)), None)
        if bus is None:
            continue
        t_f, forces = frames.signals(codecs[bus], forces_name, ["fz"])
        t, torques = frames.signals(codecs[bus], torques_name, ["tx", "ty"])
        if len(t_f) and len(t):
            fz = np.interp(t, t_f, forces["fz"])
            series[side] = np.column_stack([t, torques["tx"], torques["ty"], fz])
    if not series:
        return False
    fig, axes = plt.subplots(len(series), 2, figsize=(12, 3.2 * len(series)), squeeze=False)
    for row, (side, a) in zip(axes, series.items(), strict=True):
        t = a[:, 0] / 1e9
        limits = np.array([foot.torque_limits(fz) for fz in a[:, 3]])
        for ax, k, name, lever in ((row[0], 1, "T_x", "l_y"), (row[1], 2, "T_y", "l_x")):
            limit = limits[:, k - 1]
            ax.plot(t, a[:, k], label=f"{name} measured")
            ax.fill_between(t, -limit, limit, alpha=0.15, label=f"±0.5·F_z·{lever} (eq. 4)")
            ax.set(xlabel="t [s]", ylabel="[N·m]", title=f"foot {side}: {name}")
            ax.legend(fontsize=8)
    return _save(fig, path)


def _bus_load(frames: LoggedFrames, matrix: CommunicationMatrix, path: Path) -> bool:
    if not len(frames):
        return False
    fig, ax = plt.subplots(figsize=(12, 3.5))
    bits = exact_bits_many(frames.frame_id, frames.payload, frames.dlc, frames.extended)
    origin = int(frames.end_ns[0])
    for code in np.argsort(frames.buses).tolist():  # buses by name
        bus, rows = frames.buses[code], frames.bus == code
        if not rows.any():
            continue
        rate = matrix.buses[bus].bitrate if bus in matrix.buses else 1_000_000
        busy = -(-bits[rows] * 1_000_000_000 // rate)  # transmission_ns, frame by frame
        bins = (frames.end_ns[rows] - origin) // LOAD_WINDOW_NS
        load = np.bincount(bins, weights=busy) / LOAD_WINDOW_NS
        ax.step(np.arange(len(load)) * LOAD_WINDOW_NS / 1e9, 100 * load, where="post", label=bus)
    ax.set(xlabel="t [s] from the first frame", ylabel="load [%]", title=f"bus load per {LOAD_WINDOW_NS / 1e6:g} ms")
    ax.legend(fontsize=8)
    return _save(fig, path)


def _latency(frames: LoggedFrames, path: Path) -> bool:
    if not len(frames):
        return False
    fig, ax = plt.subplots(figsize=(12, 3.5))
    latency = (frames.end_ns - frames.queued_ns) / 1e3
    for code in np.argsort(frames.buses).tolist():
        rows = frames.bus == code
        if rows.any():
            ax.hist(latency[rows], bins=60, histtype="step", label=frames.buses[code])
    ax.set(xlabel="queued → received [µs]", ylabel="frames", yscale="log", title="frame latency per bus")
    ax.legend(fontsize=8)
    return _save(fig, path)


# --- page -----------------------------------------------------------------------------------------------------
def _table(header: list[str], rows: list[list[str]]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>" for row in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def _timing_table(r: TimingReport) -> str:
    buses = _table(
        ["bus", "frames", "mean load", "peak load", "mean (worst case)", "peak (worst case)"],
        [
            [
                bus,
                str(b.frames),
                f"{b.mean_load:.1%}",
                f"{b.peak_load:.1%}",
                f"{b.mean_load_worst_case:.1%}",
                f"{b.peak_load_worst_case:.1%}",
            ]
            for bus, b in r.buses.items()
        ],
    )
    messages = _table(
        ["message", "bus", "count", "cycle [ms]", "period [ms]", "jitter [ms]", "max gap [ms]"],
        [
            [
                name,
                m.bus,
                str(m.count),
                f"{m.cycle_ms:g}",
                f"{m.period_ms:.3f}",
                f"{m.jitter_ms:.3f}",
                f"{m.max_gap_ms:.3f}",
            ]
            for name, m in r.messages.items()
        ],
    )
    latencies = _table(
        ["latency", "n", "p50 [µs]", "p99 [µs]", "max [µs]"],
        [
            [label, str(p.count), f"{p.p50:.1f}", f"{p.p99:.1f}", f"{p.max:.1f}"]
            for label, p in (
                ("SYNC → feedback", r.sync_to_feedback_us),
                ("sample → setpoint", r.sample_to_setpoint_us),
                ("setpoint → motor", r.setpoint_to_motor_us),
                ("host compute", r.host_compute_us),
            )
        ],
    )
    summary = (
        f"<p>{r.duration_s:.3f} s of traffic; host cycles {r.host_cycles}, deadline misses {r.deadline_misses}, "
        f"unknown frames {r.unknown_frames}, invalid frames {r.invalid_frames}</p>"
    )
    return summary + buses + latencies + messages


def _page(log: BenchLogReader, sections: list[tuple[str, str]]) -> str:
    meta = log.metadata.get("bench", {})
    facts = ", ".join(
        f"{k} {html.escape(str(meta[k]))}"
        for k in ("scenario", "clock", "seed", "duration_s", "git_commit")
        if k in meta
    )
    body = "".join(f"<h2>{html.escape(title)}</h2>{content}" for title, content in sections)
    style = (
        "body{font-family:sans-serif;max-width:1300px;margin:auto}img{max-width:100%}"
        "table{border-collapse:collapse;margin:8px 0}td,th{border:1px solid #ccc;padding:2px 6px;font-size:13px}"
    )
    title = html.escape(f"johnnie-bench report: {log.path.name}")
    head = f"<head><meta charset='utf-8'><title>{title}</title><style>{style}</style></head>"
    return f"<!doctype html><html>{head}<body><h1>{title}</h1><p>{facts}</p>{body}</body></html>\n"
