"""The command blocks of the study page (docs/study.md) run, as :mod:`test_doc_commands` runs
every other page's, from a file of their own so that the test workers share the longest
pages."""

import pathlib

import pytest

from test_doc_commands import run_page, runnable_pages


@pytest.mark.parametrize("page", runnable_pages(pathlib.Path(__file__).name))
def test_the_pages_command_blocks_run(page, tmp_path):
    run_page(page, tmp_path)
