"""Shell completion of the ``zenfleet`` command (argcomplete).

The shell runs ``zenfleet`` itself with argcomplete's environment set; :func:`complete` then
builds a parser of every verb in which only the verb being typed has its real options (its
module's ``build_parser``), so a press of tab imports that verb's module alone, and exits.
Enable it in bash with ``eval "$(register-python-argcomplete zenfleet)"`` (docs/operations.md).
"""

from __future__ import annotations

import argparse
import importlib
import os
import shlex
from collections.abc import Callable
from typing import Final

from zenfleet_protocol.process import OneLineParser

#: verb -> (module, function) that builds its parser.
PARSERS: Final = {
    "up": ("zenfleet.up", "build_parser"),
    "router": ("zenfleet.router", "build_parser"),
    "world": ("zenfleet_world.cli", "build_parser"),
    "agent": ("zenfleet_agent.cli", "build_parser"),
    "spawn": ("zenfleet.spawn", "build_parser"),
    "operator": ("zenfleet_operator.operator_cli", "build_parser"),
    "monitor": ("zenfleet_operator.monitor_cli", "build_parser"),
    "scenarios": ("zenfleet.scenarios_cmd", "build_parser"),
    "bench": ("zenfleet.bench.cli", "build_parser"),
    "echo": ("zenfleet.bus_tools", "build_echo_parser"),
    "hz": ("zenfleet.bus_tools", "build_hz_parser"),
}


def verb_parser(verb: str) -> argparse.ArgumentParser:
    """The real parser of ``verb``."""
    module, function = PARSERS[verb]
    build: Callable[[], argparse.ArgumentParser] = getattr(
        importlib.import_module(module), function
    )
    return build()


def completion_parser(words: list[str], helps: dict[str, str]) -> argparse.ArgumentParser:
    """``zenfleet`` with a sub-parser per verb; the one named in ``words`` (the command line
    so far, without ``zenfleet``) is the verb's real parser."""
    top = OneLineParser(prog="zenfleet", add_help=False)
    top.add_argument("--version", action="store_true")
    subs = top.add_subparsers(dest="verb", parser_class=argparse.ArgumentParser)
    typed = next((w for w in words if w in PARSERS), None)
    for verb in PARSERS:
        parents = [verb_parser(verb)] if verb == typed else []
        subs.add_parser(verb, parents=parents, add_help=False, help=helps.get(verb))
    return top


def complete(helps: dict[str, str]) -> None:
    """When the shell asks for completions (argcomplete's environment), answer and exit;
    otherwise return at once."""
    if "_ARGCOMPLETE" not in os.environ:
        return
    import argcomplete

    line = os.environ.get("COMP_LINE", "")
    point = int(os.environ.get("COMP_POINT", len(line)))
    try:
        words = shlex.split(line[:point])[1:]
    except ValueError:  # an open quote
        words = line[:point].split()[1:]
    argcomplete.autocomplete(completion_parser(words, helps))
