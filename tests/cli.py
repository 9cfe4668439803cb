"""rest.py's command line run inside the test's own process: the line under rest.py's `if __name__ == "__main__":`,
so that a table of refused values costs milliseconds a row instead of a fresh Python importing torch. A few tests of
each kind still start the real process, to show that the command itself exits with status 2 and no traceback."""

import sys

import pytest
import tyro

import rest


def refused_in_process(capsys, monkeypatch, *argv, before="open_run_folder"):
    """`python rest.py *argv` in this process, refused before rest.py calls `before` (opening the run folder, or
    "train"): exit status 2 and one line on stderr (returned). A command that gets that far fails the test instead."""
    def reached(*args, **kwargs):
        raise AssertionError(f"rest.py {' '.join(argv)} got past its checks to {before}")

    monkeypatch.setattr(rest, before, reached)
    monkeypatch.setattr(sys, "argv", ["rest.py", *argv])
    capsys.readouterr()
    with pytest.raises(SystemExit) as exit:
        rest.main(tyro.cli(rest.Args, args=list(argv)), given=rest.typed_flags(list(argv), rest.Args.__annotations__))
    err = capsys.readouterr().err
    assert exit.value.code == 2, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    return lines[0]
