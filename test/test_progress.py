# SPDX-License-Identifier: Apache-2.0
"""The progress report: a bar redrawn in place on a terminal, lines at intervals otherwise."""

import io
from types import SimpleNamespace

from friction_servo_ros.commands.experiment import wait_for_the_run
from friction_servo_ros.commands.progress import BAR_WIDTH, Progress


class Terminal(io.StringIO):
    def isatty(self):
        return True


def test_on_a_terminal_the_bar_is_redrawn_in_place_and_ends_with_a_newline():
    out = Terminal()
    bar = Progress(10.0, stream=out)
    bar.update(2.5, "sim 2.50 s, a longer text")
    bar.update(5.0, "sim 5.00 s")
    bar.update(10.0, "done", final=True)
    frames = out.getvalue().split("\r")[1:]
    assert frames[0].startswith(
        "[" + "#" * (BAR_WIDTH // 4) + "." * (BAR_WIDTH - BAR_WIDTH // 4) + "]"
    )
    assert (
        frames[1].rstrip()
        == "[" + "#" * (BAR_WIDTH // 2) + "." * (BAR_WIDTH // 2) + "] sim 5.00 s"
    )
    assert len(frames[1]) == len(frames[0])          # the longer line before is blanked out
    assert frames[2] == ("[" + "#" * BAR_WIDTH + "] done").ljust(len(frames[1].rstrip())) + "\n"
    assert out.getvalue().count("\n") == 1


def test_off_a_terminal_it_prints_plain_lines_at_most_every_interval_and_the_last():
    out = io.StringIO()
    bar = Progress(4, stream=out, interval=3600.0)
    for done in range(4):
        bar.update(done, f"{done}/4")
    bar.update(4, "4/4 done", final=True)
    lines = out.getvalue().splitlines()
    assert "\r" not in out.getvalue()
    assert lines == ["[" + "." * BAR_WIDTH + "] 0/4", "[" + "#" * BAR_WIDTH + "] 4/4 done"]


def test_progress_beyond_the_total_fills_the_bar_and_no_more():
    out = io.StringIO()
    Progress(1.0, stream=out, interval=0.0).update(3.0, "over")
    assert out.getvalue() == "[" + "#" * BAR_WIDTH + "] over\n"


def test_a_runs_last_line_counts_its_cycles_from_the_plant_log_when_no_diagnostics_came(
    tmp_path, capsys
):
    # The short run's /diagnostics can all be gone before the watch has discovered the plant.
    log = tmp_path / "plant.log"
    log.write_text("[INFO] [1.0] [plant]: run of 0.5 s complete: 500 cycles in 0.812 s wall "
                   "(616 cycles/s, 0.62x real time); missed commands: 0\n")
    finished = SimpleNamespace(process=SimpleNamespace(poll=lambda: 0), log=log)
    wait_for_the_run(finished, 0.5, 1000.0, SimpleNamespace(cycles=0))
    last = capsys.readouterr().err.splitlines()[-1]
    assert last.startswith("[" + "#" * BAR_WIDTH + "] sim 0.50 / 0.5 s") and last.endswith(
        " 500 cycles"
    )
