"""The `antherjax` command's entry point (antherjax_launch): Ctrl-C while the package (and
JAX) is still being imported ends in one line and status 130, not a traceback, and is not
lost in JAX's garbage-collection callback."""

import signal
import sys

import antherjax_launch


class InterruptingFinder:
    """A meta-path finder that raises Ctrl-C when `antherjax.cli` is imported."""

    def find_spec(self, name, path=None, target=None):
        if name == "antherjax.cli":
            raise KeyboardInterrupt
        return None


def test_ctrl_c_while_the_package_imports_is_one_line(monkeypatch, capsys):
    monkeypatch.delitem(sys.modules, "antherjax.cli", raising=False)
    monkeypatch.setattr(sys, "meta_path", [InterruptingFinder()] + sys.meta_path)
    assert antherjax_launch.main() == 130
    assert capsys.readouterr().err == "antherjax: interrupted\n"


class SignallingFinder:
    """A meta-path finder that sends this process SIGINT (a real Ctrl-C) when `antherjax.cli`
    is imported, and lets the import go on."""

    def find_spec(self, name, path=None, target=None):
        if name == "antherjax.cli":
            signal.raise_signal(signal.SIGINT)
        return None


def test_ctrl_c_during_the_import_is_acted_on_after_it(monkeypatch, capsys):
    # Raised in the import, it could land in a gc callback, which swallows it: it is noted
    # instead, the import finishes, and the command stops there.
    monkeypatch.delitem(sys.modules, "antherjax.cli", raising=False)
    monkeypatch.setattr(sys, "meta_path", [SignallingFinder()] + sys.meta_path)
    assert antherjax_launch.main() == 130
    assert capsys.readouterr().err == "antherjax: interrupted\n"
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_the_entry_point_runs_the_cli(monkeypatch, capsys):
    monkeypatch.setattr(sys, "argv", ["antherjax", "--help"])
    try:
        antherjax_launch.main()
    except SystemExit as end:  # argparse's --help
        assert end.code == 0
    assert "usage: antherjax" in capsys.readouterr().out
