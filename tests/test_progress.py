"""Progress: a bar only on a terminal; into a file, a short line every few seconds; nothing when off."""

import io

from vane_dem import progress


class Tty(io.StringIO):
    def isatty(self):
        return True


def test_line_progress_into_a_file_writes_plain_lines(monkeypatch):
    buf = io.StringIO()
    monkeypatch.setattr(progress.sys, "stderr", buf)
    p = progress.progress(total=10.0, desc="run", unit="s sim", enabled=True)
    assert isinstance(p, progress.LineProgress)
    p.interval = 0.0  # every update writes, so the test needs no sleep
    p.update(2.5)
    p.set_postfix_str("800 steps/s")
    p.update(2.5)
    p.close()
    lines = buf.getvalue().splitlines()
    assert lines[0].startswith("run: 2.5/10 s sim (") and "\r" not in buf.getvalue()
    assert lines[1].endswith("800 steps/s") and lines[1].startswith("run: 5/10")


def test_no_line_before_the_interval_and_nothing_when_off(monkeypatch):
    buf = io.StringIO()
    monkeypatch.setattr(progress.sys, "stderr", buf)
    p = progress.progress(total=3, desc="runs", enabled=True)
    p.update(1)
    assert buf.getvalue() == ""  # the first line waits LOG_INTERVAL seconds
    off = progress.progress(total=3, desc="runs", enabled=False)
    off.update(1)
    off.close()
    assert buf.getvalue() == ""


def test_a_terminal_gets_a_tqdm_bar(monkeypatch):
    monkeypatch.setattr(progress.sys, "stderr", Tty())
    bar = progress.progress(total=3, desc="runs", enabled=True)
    assert type(bar).__name__ == "tqdm"
    bar.close()
