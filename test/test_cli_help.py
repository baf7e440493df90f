"""Every command's ``--help`` renders: argparse expands ``%`` in help texts, so a stray one
(``40% of``) turns ``--help`` into a traceback."""

from __future__ import annotations

import argparse
import subprocess
import sys

import pytest

from dosoc_ros.cli import build_parser, main


def _commands(parser: argparse.ArgumentParser, prefix: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    out = [prefix]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                out += _commands(sub, (*prefix, name))
    return out


@pytest.mark.parametrize("command", _commands(build_parser()), ids=lambda c: " ".join(c) or "dosoc")
def test_help_renders(command, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main([*command, "--help"])
    assert exit_info.value.code == 0
    assert "usage:" in capsys.readouterr().out


def test_a_reader_that_leaves_early_ends_the_command_quietly():
    # ``dosoc data panasonic --list | head -1``: the pipe closes before the listing is written
    # (here before the interpreter has even imported the command).
    code = "import sys; from dosoc_ros.cli import main; sys.exit(main(['data', 'panasonic', '--list']))"
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=60) in (0, 141)
    assert "Traceback" not in err and "BrokenPipeError" not in err
