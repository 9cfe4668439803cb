"""How the tests check a refusal: exit status 2 and one line on stderr, from a `python rest.py ...` process or from
a call in the test's own process. refused_in_process runs rest.py's command line (the line under its
`if __name__ == "__main__":`) in this process, so that a table of refused values costs milliseconds a row instead of
a fresh Python importing torch; a few tests of each kind still start the real process, to show that the command
itself exits with status 2 and no traceback."""

import sys

import pytest
import tyro

import rest


def one_line(stderr):
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1, stderr
    return lines[0]


def refused_cli(result):
    """The refusal of a command line: exit status 2, one line on stderr, no traceback; returns the line."""
    assert result.returncode == 2, result.stdout + result.stderr
    assert "Traceback" not in result.stderr
    return one_line(result.stderr)


def refused(capsys, call, *args):
    """The same in-process: call(*args) exits with status 2 and writes one line on stderr; returns the line."""
    capsys.readouterr()
    with pytest.raises(SystemExit) as exit:
        call(*args)
    assert exit.value.code == 2
    return one_line(capsys.readouterr().err)


def refused_in_process(capsys, monkeypatch, *argv, before="open_run_folder"):
    """`python rest.py *argv` in this process, refused before rest.py calls `before` (opening the run folder, or
    "train"): exit status 2 and one line on stderr (returned). A command that gets that far fails the test instead."""
    def reached(*args, **kwargs):
        raise AssertionError(f"rest.py {' '.join(argv)} got past its checks to {before}")

    monkeypatch.setattr(rest, before, reached)
    monkeypatch.setattr(sys, "argv", ["rest.py", *argv])
    return refused(capsys, lambda: rest.main(tyro.cli(rest.Args, args=list(argv)),
                                             given=rest.typed_flags(list(argv), rest.Args.__annotations__)))
