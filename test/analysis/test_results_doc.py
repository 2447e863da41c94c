"""docs/results.md quotes exactly what `exo-rmrctc results` computes."""
import pathlib

import pytest

from exo_rmrctc.analysis import results

DOC = pathlib.Path(__file__).resolve().parents[2] / 'docs' / 'results.md'


def test_update_and_stale_find_every_block():
    text = DOC.read_text()
    blocks = {name: f'fresh {name}' for name in results.BLOCKS}
    fresh = results.update(text, blocks)
    assert results.stale(fresh, blocks) == []
    assert results.stale(text.replace('<!-- end: hold -->', ''), blocks).count('hold') == 1
    for name in results.BLOCKS:
        assert f'<!-- generated: {name} -->\nfresh {name}\n<!-- end: {name} -->' in fresh


@pytest.mark.slow
def test_results_doc_figures_are_what_the_code_gives():
    # every simulation, sweep and Monte Carlo sample the document quotes, run again
    blocks = results.generate(processes=2)
    assert results.stale(DOC.read_text(), blocks) == [], (
        'docs/results.md is stale: run exo-rmrctc results --update docs/results.md')
