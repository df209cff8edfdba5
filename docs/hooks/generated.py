"""MkDocs hook: reference sections generated from the code, never copied by hand.

* ``<!-- scenario-keys -->``: the scenario reference, from the table the parser uses
  (:data:`oed.scenario.keys.KEYS`);
* ``<!-- command-help -->``: every sub-command's ``--help``, from the argparse parser the
  ``thrust-oed`` command runs (:func:`oed.cli.build_parser`).
"""

import os

KEYS_MARKER = "<!-- scenario-keys -->"
HELP_MARKER = "<!-- command-help -->"


def command_help() -> str:
    os.environ["COLUMNS"] = "100"  # argparse wraps to the terminal width
    from oed.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    out = []
    for name, p in sub.choices.items():
        out += [f"### `thrust-oed {name}`", "", "```text", p.format_help().rstrip(), "```", ""]
    return "\n".join(out)


def on_page_markdown(markdown, page, config, files):
    if KEYS_MARKER in markdown:
        from oed.scenario.keys import reference_markdown

        markdown = markdown.replace(KEYS_MARKER, reference_markdown(heading_level=2))
    if HELP_MARKER in markdown:
        markdown = markdown.replace(HELP_MARKER, command_help())
    return markdown
