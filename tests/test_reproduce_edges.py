"""The edges of ``bondpbc reproduce``: the process ends without the interpreter's
teardown when run as the program, and returns normally when called with arguments."""

from __future__ import annotations

import argparse
import sys

import pytest

from bondpbc import cli


class _Exited(BaseException):  # past main's handlers, like the real exit
    def __init__(self, code: int) -> None:
        super().__init__(code)
        self.code = code


def _fake_reproduce(args: argparse.Namespace) -> int:
    print(f"report in {args.out}", end="")  # no newline: only a flush writes it out
    return 0


def _exit(code: int) -> None:
    raise _Exited(code)


def test_run_as_the_program_flushes_then_exits_at_once(
    monkeypatch: pytest.MonkeyPatch, capfd: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(cli, "_cmd_reproduce", _fake_reproduce)
    monkeypatch.setattr(sys, "argv", ["bondpbc", "reproduce", "--out", "somewhere"])
    monkeypatch.setattr("os._exit", _exit)
    with pytest.raises(_Exited) as got:
        cli.main()
    assert got.value.code == 0
    assert capfd.readouterr().out == "report in somewhere"


def test_called_with_arguments_returns(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(cli, "_cmd_reproduce", _fake_reproduce)
    monkeypatch.setattr("os._exit", _exit)
    assert cli.main(["reproduce", "--out", "elsewhere"]) == 0


def test_other_commands_return(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(sys, "argv", ["bondpbc", "models", "--json"])
    monkeypatch.setattr("os._exit", _exit)
    assert cli.main() == 0
