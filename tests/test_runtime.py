"""app.runtime's speed-ups of Taichi's kernel front end change only how often it reads sources:
what it reads is what inspect and textwrap give."""
import inspect
import textwrap

import pytest


def _pinned_taichi():
    import taichi as ti

    if ti.__version__ != (1, 7, 4):
        pytest.skip("the front-end speed-ups are only installed for the pinned Taichi 1.7.4")
    from taichi.lang import kernel_impl

    return kernel_impl


def test_a_functions_source_is_read_once_and_is_what_inspect_reads():
    kernel_impl = _pinned_taichi()
    from fissure.render.shade import lit_fraction

    raw = lit_fraction.func.func  # the Python function behind the ti.func
    lines, start = kernel_impl.getsourcelines(raw)
    assert raw in kernel_impl.getsourcelines.looked_up  # kept: later calls do not read the file again
    assert (lines, start) == inspect.getsourcelines(raw)
    assert kernel_impl.getsourcefile(raw) == inspect.getsourcefile(raw)
    lines.append("# a caller's edit of its copy")
    again, _ = kernel_impl.getsourcelines(raw)
    assert again == inspect.getsourcelines(raw)[0]
    assert again is not kernel_impl.getsourcelines(raw)[0]  # each caller gets its own list


def test_the_line_filling_and_dedent_taichi_applies_are_unchanged():
    kernel_impl = _pinned_taichi()
    for line in ("\tx = a  +  b\n", "    if q:\t# note", "", "  " + "y" * 120):
        assert kernel_impl.textwrap.fill(line, tabsize=4, width=9999) == textwrap.fill(line, tabsize=4, width=9999)
    block = "    def f(x):\n        return x\n"
    assert kernel_impl.textwrap.dedent(block) == textwrap.dedent(block)
