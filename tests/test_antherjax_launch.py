"""The `antherjax` command's entry point (antherjax_launch): Ctrl-C while the package (and
JAX) is still being imported ends in one line and status 130, not a traceback, and is not
lost in JAX's garbage-collection callback."""

import signal
import sys

import pytest

import antherjax_launch


def raise_ctrl_c():
    raise KeyboardInterrupt


def send_sigint():  # a real Ctrl-C: the handler runs, the import goes on
    signal.raise_signal(signal.SIGINT)


class CtrlCFinder:
    """A meta-path finder that does `action` when `antherjax.cli` is imported."""

    def __init__(self, action):
        self.action = action

    def find_spec(self, name, path=None, target=None):
        if name == "antherjax.cli":
            self.action()
        return None


# Raised in the import, Ctrl-C could land in a gc callback, which swallows it: a real one is
# noted instead, the import finishes, and the command stops there.
@pytest.mark.parametrize("action", [raise_ctrl_c, send_sigint])
def test_ctrl_c_while_the_package_imports_is_one_line(action, monkeypatch, capsys):
    monkeypatch.delitem(sys.modules, "antherjax.cli", raising=False)
    monkeypatch.setattr(sys, "meta_path", [CtrlCFinder(action)] + sys.meta_path)
    assert antherjax_launch.main() == 130
    assert capsys.readouterr().err == "antherjax: interrupted\n"
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_the_entry_point_runs_the_cli(monkeypatch, capsys):
    monkeypatch.setattr(sys, "argv", ["antherjax", "--help"])
    with pytest.raises(SystemExit) as end:  # argparse's --help
        antherjax_launch.main()
    assert end.value.code == 0
    assert "usage: antherjax" in capsys.readouterr().out
