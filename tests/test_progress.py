"""Progress output: a bar on a terminal, a few plain lines in a log."""

import io

from ridepsd.progress import ProgressBar


class Terminal(io.StringIO):
    def isatty(self):
        return True


def test_in_a_log_a_thousand_updates_give_a_few_lines_ending_with_the_total():
    log = io.StringIO()
    bar = ProgressBar(1000, "precompute", "speeds", stream=log, every_s=3600.0)
    for done in range(1, 1001):
        bar.update(done)
    bar.close()
    lines = log.getvalue().splitlines()
    # the first update and the last one; nothing in between within the hour
    assert len(lines) == 2 and "\r" not in log.getvalue()
    assert "1000/1000 speeds" in lines[-1]


def test_on_a_terminal_the_bar_is_redrawn_in_place():
    screen = Terminal()
    bar = ProgressBar(3, "precompute", "speeds", stream=screen)
    for done in (1, 2, 3):
        bar.update(done)
    bar.close()
    assert screen.getvalue().count("\r") == 3 and screen.getvalue().endswith("\n")
