"""Every data_prep/*.py option has a help text and its default shows in --help (issue 14)."""

import argparse
import importlib.util
from pathlib import Path

import pytest

SCRIPTS = sorted((Path(__file__).resolve().parents[1] / "data_prep").glob("*.py"))


class _Captured(Exception):
    pass


def _parsers(script: Path, monkeypatch) -> list[argparse.ArgumentParser]:
    """The script's parser (and its sub-command parsers), captured at parse_args."""
    spec = importlib.util.spec_from_file_location(f"prep_{script.stem}", script)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    captured = []

    def capture(self, *args, **kwargs):
        captured.append(self)
        raise _Captured

    monkeypatch.setattr(argparse.ArgumentParser, "parse_args", capture)
    with pytest.raises(_Captured):
        module.main([])
    parsers = list(captured)
    for action in captured[0]._actions:
        if isinstance(action, argparse._SubParsersAction):
            parsers += list(action.choices.values())
    return parsers


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.name)
def test_every_option_has_help_and_shows_its_default(script, monkeypatch):
    assert len(SCRIPTS) >= 7
    for parser in _parsers(script, monkeypatch):
        assert issubclass(parser.formatter_class, argparse.ArgumentDefaultsHelpFormatter)
        for action in parser._actions:
            if isinstance(action, argparse._HelpAction | argparse._SubParsersAction):
                continue
            assert action.help, f"{script.name} {parser.prog}: {action.dest} has no help text"
        text = parser.format_help()
        for action in parser._actions:
            if action.option_strings and action.default not in (None, False, "==SUPPRESS=="):
                shown = f"(default: {action.default})"
                assert shown in " ".join(text.split()), f"{script.name}: {action.dest} {shown}"
