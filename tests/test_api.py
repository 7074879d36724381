"""The curated public API: what ``import ridepsd`` offers, documented and runnable."""

import doctest
import pydoc
import warnings

import pytest

import ridepsd

ENTRY_POINTS = [n for n in ridepsd.__all__ if n not in ("__version__", "CHANNELS")]


def test_help_shows_every_public_entry_point():
    text = pydoc.render_doc(ridepsd, renderer=pydoc.plaintext)
    for name in [*ENTRY_POINTS, "CHANNELS"]:
        assert name in text
    assert f"VERSION\n    {ridepsd.__version__}" in text


def test_every_channel_in_the_table_has_a_unit_with_a_psd_unit():
    # CHANNELS is data (no docstring of its own): its entries carry their units
    for name, spec in ridepsd.CHANNELS.items():
        assert spec.name == name and spec.psd_unit.endswith("/Hz")


@pytest.mark.parametrize("name", ENTRY_POINTS)
def test_every_entry_point_has_a_numpydoc_docstring_with_examples(name):
    doc = getattr(ridepsd, name).__doc__ or ""
    summary = doc.strip().splitlines()[0]
    assert summary and summary[0].isupper()
    examples = [n for n in ("Examples\n    --------", "Examples\n--------") if n in doc]
    if name not in ("NotPreparedError", "RidepsdWarning"):  # exception classes: no example
        assert examples, f"{name} has no Examples section"


@pytest.mark.parametrize("name", ENTRY_POINTS)
def test_the_examples_of_every_entry_point_run(name):
    tests = doctest.DocTestFinder(recurse=False).find(getattr(ridepsd, name), name)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ridepsd.RidepsdWarning)  # the paper's undamped rail
        for test in tests:
            runner.run(test)
    assert runner.failures == 0
    if name not in ("NotPreparedError", "RidepsdWarning"):
        assert runner.tries > 0
