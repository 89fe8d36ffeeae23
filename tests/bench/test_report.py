"""The HTML report: every plot from the reference log, only what a log has, and the timing table."""

from __future__ import annotations

from pathlib import Path

from bench.cli import main
from tests.bench.test_replay import write_small_log

REFERENCE = Path(__file__).resolve().parents[1] / "reference_logs" / "stand.mcap"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_report_of_a_bench_run_has_every_plot_and_the_timing_table(tmp_path, capsys):
    out = tmp_path / "report"
    assert main(["report", str(REFERENCE), "-o", str(out)]) == 0
    assert "with 5 plots" in capsys.readouterr().out
    page = (out / "index.html").read_text()
    for name in ("cog_zmp.png", "joints.png", "ankle_torques.png", "bus_load.png", "latency.png"):
        assert f'src="{name}"' in page
        data = (out / name).read_bytes()
        assert data.startswith(PNG_MAGIC) and len(data) > 10_000
    assert "SYNC → feedback" in page and "FEEDBACK_KNEE_L" in page and "scenario stand" in page
    assert "not in this log" not in page


def test_report_of_a_log_without_plant_or_signals_says_what_is_missing(tmp_path, capsys):
    log = tmp_path / "small.mcap"
    write_small_log(log)
    out = tmp_path / "report"
    assert main(["report", str(log), "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "with 2 plots" in printed and "COG and ZMP: not in this log" in printed
    assert (out / "bus_load.png").exists() and not (out / "cog_zmp.png").exists()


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
