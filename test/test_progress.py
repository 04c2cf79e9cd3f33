"""The progress report: a bar redrawn in place on a terminal, plain lines at intervals otherwise."""
import io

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
    assert frames[0].startswith("[" + "#" * (BAR_WIDTH // 4) + "." * (BAR_WIDTH - BAR_WIDTH // 4) + "]")
    assert frames[1].rstrip() == "[" + "#" * (BAR_WIDTH // 2) + "." * (BAR_WIDTH // 2) + "] sim 5.00 s"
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
