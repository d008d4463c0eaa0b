"""tests/tools.py: a missing tool skips a test locally and fails it under CI."""

from __future__ import annotations

import pytest

import tools


@pytest.fixture
def missing(monkeypatch):
    """The Graphviz entry, as if `dot` were not installed."""
    monkeypatch.setitem(tools.TOOLS, "dot", tools.Tool("Graphviz", "apt-get install graphviz",
                                                       lambda: None))


@pytest.mark.parametrize("value", ["", "0", "false"])
def test_missing_tool_skips_outside_ci_with_the_reason(missing, monkeypatch, value):
    monkeypatch.setenv("CI", value)
    with pytest.raises(pytest.skip.Exception) as out:
        tools.require_tool("dot", "draw the graph")
    assert str(out.value) == ("Graphviz ('dot') is not installed, needed to draw the graph: "
                              "apt-get install graphviz")


@pytest.mark.parametrize("value", ["true", "TRUE", "1"])
def test_missing_tool_fails_under_ci(missing, monkeypatch, value):
    monkeypatch.setenv("CI", value)
    with pytest.raises(pytest.fail.Exception) as out:
        tools.require_tool("dot", "draw the graph")
    assert str(out.value).startswith("CI: Graphviz ('dot') is not installed")


def test_present_tool_gives_its_path(monkeypatch):
    monkeypatch.setitem(tools.TOOLS, "dot", tools.Tool("Graphviz", "-", lambda: "/opt/dot"))
    monkeypatch.setenv("CI", "true")
    assert tools.require_tool("dot", "draw the graph") == "/opt/dot"


def test_decorated_test_checks_when_it_runs(missing, monkeypatch):
    monkeypatch.delenv("CI", raising=False)
    ran = []
    check = tools.needs_tool("dot", "draw the graph")(lambda: ran.append(1))
    with pytest.raises(pytest.skip.Exception):
        check()
    assert ran == []


def test_missing_module_skips_locally_and_fails_under_ci(monkeypatch):
    name = "rigc_no_such_module_for_this_test"
    monkeypatch.delenv("CI", raising=False)
    with pytest.raises(pytest.skip.Exception, match=f"'{name}' is not importable"):
        tools.require_module(name, "test")
    monkeypatch.setenv("CI", "true")
    with pytest.raises(pytest.fail.Exception, match=f"CI: Python module '{name}'"):
        tools.require_module(name, "test")
    assert tools.require_module("json", "test").dumps([1]) == "[1]"
