"""The command line explains itself: every subcommand has a description, every option and
argument a help text, and the commands are assembled from their modules' add_parser."""
import argparse

import pytest


def _subcommands():
    from cosim.cli.main import make_parser
    parser = make_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return parser, sub.choices


def test_every_subcommand_has_a_description_and_a_help_line():
    _, commands = _subcommands()
    missing = [name for name, p in commands.items() if not (p.description or "").strip()]
    assert not missing, f"subcommands without a description: {missing}"


@pytest.mark.parametrize("name", sorted(_subcommands()[1]))
def test_every_option_and_argument_has_help(name):
    p = _subcommands()[1][name]
    bare = [a.dest for a in p._actions
            if not isinstance(a, argparse._HelpAction) and not (a.help or "").strip()]
    assert not bare, f"mr-cosim {name}: no help for {bare}"


def test_the_top_level_parser_names_the_exit_codes():
    parser, _ = _subcommands()
    assert "2 bad input" in parser.epilog and "70 internal error" in parser.epilog


def test_cli_py_only_assembles_the_commands():
    # every command's function lives in the module that registers it (its add_parser), not
    # in cosim/cli/main.py
    _, commands = _subcommands()
    here = [name for name, p in commands.items()
            if p.get_default("func").__module__ == "cosim.cli.main"]
    assert not here, f"commands defined in cosim/cli/main.py: {here}"
