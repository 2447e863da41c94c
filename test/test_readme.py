"""The README says what the code does: its topic table is the contract's."""
import pathlib

from exo_rmrctc.io.node_table import topic_table

README = pathlib.Path(__file__).resolve().parents[1] / 'README.md'


def test_the_readme_topic_table_is_the_contracts():
    assert topic_table() in README.read_text(), 'print io.node_table.topic_table() into README.md'
