"""The --help descriptions built from the subcommands' module docstrings (commands/common.py)."""

from __future__ import annotations

import argparse

import pytest

from xsarm_twist.commands import analyze, demo, derive
from xsarm_twist.commands.common import doc_description

DOC = """``xsarm-twist x``: do the thing,  twice.

First paragraph, wrapped
over   two lines.

Second paragraph, left out.
"""


def test_doc_description_is_summary_and_first_paragraph_unwrapped():
    assert doc_description(DOC) == "Do the thing, twice. First paragraph, wrapped over two lines."


@pytest.mark.parametrize("module", [demo, analyze, derive], ids=lambda m: m.__name__.rsplit(".", 1)[1])
def test_subcommand_description_is_its_docstring_summary_and_first_paragraph(module):
    parser = module.add_parser(argparse.ArgumentParser().add_subparsers())
    paragraphs = module.__doc__.split("\n\n")
    summary = paragraphs[0].split(": ", 1)[1]
    words = (summary + " " + paragraphs[1]).split()
    assert parser.description.split() == [words[0][:1].upper() + words[0][1:], *words[1:]]
