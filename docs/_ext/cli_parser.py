"""The ``minitaxis`` parser as the CLI page shows it (``docs/cli.md``).

The very parser the command uses (:func:`minitaxis.cli.build_parser`), except that each
subcommand's epilog, laid out for a terminal (aligned columns, hanging indents), is shown
as the terminal shows it: a literal block, not text for reStructuredText to re-flow.
"""

import argparse
import textwrap

from minitaxis.cli import build_parser


def parser():
    """The top-level parser, its subcommands' epilogs as literal blocks."""
    top = build_parser()
    for action in top._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                if sub.epilog:
                    sub.epilog = "::\n\n" + textwrap.indent(sub.epilog, "    ") + "\n"
    return top
