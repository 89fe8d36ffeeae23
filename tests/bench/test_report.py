"""The HTML report: every plot from the reference log drawing the log's data, only what a log has, and the timing
table."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bench.analysis import report as report_module
from bench.cli import main
from bench.log.log_reader import BenchLogReader
from tests.bench.test_replay import write_small_log
from tests.can_reference import frame_bits

REFERENCE = Path(__file__).resolve().parents[1] / "reference_logs" / "stand.mcap"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture
def figures(monkeypatch) -> dict:
    """The report's figures by file name, kept open when saved (caught before matplotlib closes them)."""
    caught = {}
    save = report_module._save

    def capture(fig, path):
        caught[Path(path).name] = fig
        return save(fig, path)

    monkeypatch.setattr(report_module, "_save", capture)
    monkeypatch.setattr(report_module.plt, "close", lambda fig: None)
    return caught


def test_report_of_a_log_without_plant_says_what_is_missing_and_draws_joints_from_the_raw_frames(
    tmp_path, figures, capsys
):
    """A log of raw frames only (no plant, no decoded channels): the joint plot decodes the frames themselves."""
    log = tmp_path / "small.mcap"
    write_small_log(log)
    out = tmp_path / "report"
    assert main(["report", str(log), "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "with 3 plots" in printed and "COG and ZMP: not in this log" in printed
    assert "Ankle torques and their eq. 4 limits: not in this log" in printed
    assert (out / "bus_load.png").exists() and not (out / "cog_zmp.png").exists()
    knee = next(ax for ax in figures["joints.png"].axes if ax.get_title() == "knee_l")
    (feedback,) = knee.get_lines()  # no setpoint frames in this log
    assert list(feedback.get_xdata()) == pytest.approx([k * 1e-3 + 240e-6 for k in range(20)])
    assert list(feedback.get_ydata()) == pytest.approx([0.01 * k for k in range(20)], abs=1e-4)


def test_report_bad_input_exits_2_with_one_line(tmp_path, capsys):
    foreign = tmp_path / "foreign.mcap"
    foreign.write_text("no")
    truncated = tmp_path / "truncated.mcap"
    truncated.write_bytes(REFERENCE.read_bytes()[:100_000])
    a_file = tmp_path / "file"
    a_file.write_text("")
    for argv, message in (
        ([str(foreign), "-o", str(tmp_path / "r")], "not an MCAP"),
        ([str(truncated), "-o", str(tmp_path / "r")], "recover"),
        ([str(REFERENCE), "-o", str(a_file)], "not a directory"),
    ):
        assert main(["report", *argv]) == 2
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1, err


def test_report_of_a_bench_run_has_every_plot_drawing_the_logs_data_and_the_timing_table(tmp_path, figures, capsys):
    """What the figures hold, caught before they are saved: the knee's setpoint and feedback lines are the logged
    positions, the COG line the ground truth's, and the bus-load steps of can1 the exact bits of its frames per
    10 ms (frame lengths from the bit-by-bit reference, tests/can_reference.py), as a share of 1 Mbit/s."""
    out = tmp_path / "report"
    assert main(["report", str(REFERENCE), "-o", str(out)]) == 0
    assert "with 5 plots" in capsys.readouterr().out
    page = (out / "index.html").read_text()
    for name in ("cog_zmp.png", "joints.png", "ankle_torques.png", "bus_load.png", "latency.png"):
        assert f'src="{name}"' in page and (out / name).read_bytes().startswith(PNG_MAGIC) and name in figures
    assert "SYNC → feedback" in page and "FEEDBACK_KNEE_L" in page and "scenario stand" in page
    assert "not in this log" not in page
    log = BenchLogReader(REFERENCE)

    def series(topic: str, key: str) -> tuple[list[float], list[float]]:
        records = list(log.messages([topic]))
        return [m.log_time_ns / 1e9 for m in records], [m.data[key] for m in records]

    knee = next(ax for ax in figures["joints.png"].axes if ax.get_title() == "knee_l")
    lines = {line.get_label(): (list(line.get_xdata()), list(line.get_ydata())) for line in knee.get_lines()}
    assert lines["setpoint"] == series("/can/can1/SETPOINT_KNEE_L", "position")
    assert lines["feedback"] == series("/can/can1/FEEDBACK_KNEE_L", "position")
    truth = list(log.messages(["/ground_truth"]))
    cog = next(line for line in figures["cog_zmp.png"].axes[0].get_lines() if line.get_label() == "COG x")
    assert list(cog.get_ydata()) == [m.data["com"][0] for m in truth]
    ground = figures["cog_zmp.png"].axes[1]  # a standing robot: one ground-plane window, equal aspect
    assert len(figures["cog_zmp.png"].axes) == 2 and ground.get_aspect() == 1.0
    assert np.diff(ground.get_xlim())[0] == pytest.approx(report_module.GROUND_WINDOW_M)
    assert ground.patches  # the support polygons
    frames = sorted((m.log_time_ns, m.topic.split("/")[2], m.data["id"], bytes(m.data["data"])) for m in
                    log.messages([t for t in log.topics if t.endswith("/frames")]))  # fmt: skip
    origin = frames[0][0]
    windows: dict[int, int] = {}
    for end, bus, frame_id, data in frames:
        if bus == "can1":
            window = (end - origin) // 10_000_000
            windows[window] = windows.get(window, 0) + frame_bits(frame_id, data)
    expected = [100 * windows.get(k, 0) * 1_000 / 10_000_000 for k in range(max(windows) + 1)]
    can1 = next(line for line in figures["bus_load.png"].axes[0].get_lines() if line.get_label() == "can1")
    assert list(can1.get_ydata()) == pytest.approx(expected)
    assert max(expected) > 10  # a real load, not an empty plot


def test_a_walk_s_ground_plane_is_drawn_in_windows_of_about_two_steps_from_start_to_end():
    centres = report_module.ground_windows(0.0, 11.0)  # the 20-step walk's 11 m
    half = report_module.GROUND_WINDOW_M / 2
    assert len(centres) == report_module.GROUND_WINDOWS
    assert centres[0] - half == pytest.approx(0.0) and centres[-1] + half == pytest.approx(11.0)
    assert report_module.ground_windows(0.0, 0.5) == [0.25]  # standing, a short walk: one, over the middle
    assert len(report_module.ground_windows(0.0, 2.0)) == 2
