"""The builders' shared progress bar."""

from __future__ import annotations

from motioncraft.data.progress import progress_iter


def test_progress_iter_yields_everything(capsys):
    assert list(progress_iter(range(5), 5, "counting", enabled=False)) == [0, 1, 2, 3, 4]
    assert capsys.readouterr().err == ""
    assert list(progress_iter(iter("abc"), 3, "letters")) == ["a", "b", "c"]
    captured = capsys.readouterr()
    assert "letters" in captured.err and captured.out == ""  # the bar goes to stderr
