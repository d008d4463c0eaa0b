"""The programs some tests need from outside Python, and what a test does without one.

Locally a test whose tool is missing skips, saying which tool, why the test needs it and how
to install it. Under CI (`CI=true`) it fails instead: `.ci/run` installs every tool, so a
missing one there is a broken CI machine, and a run that skipped would look green while
testing less. Tools:

* `dot` — Graphviz, draws the op graph as SVG/PNG (Debian package `graphviz`);
* `gltf-validator` — the Khronos glTF validator, an npm package run with Node;
* `chromium` — Debian's Chromium, for the viewer's browser tests.

Python packages of the `test` extra (numba, usd-core, distributed) follow the same rule
through require_module: `pip install -e '.[test]'` brings them all.
"""

from __future__ import annotations

import functools
import importlib
import os
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import pytest

VALIDATOR_PACKAGE = "gltf-validator@2.0.0-dev.3.10"


@dataclass(frozen=True)
class Tool:
    what: str
    install: str
    find: Callable[[], str | None]  # its path, or None when missing


def _gltf_validator() -> str | None:
    """The validator's npm module folder (needs `node` to run and `npm` to locate it)."""
    npm = shutil.which("npm")
    if shutil.which("node") is None or npm is None:
        return None
    root = subprocess.run([npm, "root", "-g"], capture_output=True, text=True,
                          timeout=60).stdout.strip()
    module = Path(root) / "gltf-validator"
    return str(module) if (module / "package.json").exists() else None


TOOLS = {
    "dot": Tool("Graphviz", "apt-get install graphviz", lambda: shutil.which("dot")),
    "gltf-validator": Tool("the Khronos glTF validator (Node.js)",
                           f"install Node.js and npm, then npm install -g {VALIDATOR_PACKAGE}",
                           _gltf_validator),
    "chromium": Tool("Chromium", "apt-get install chromium",
                     lambda: shutil.which("chromium") or shutil.which("chromium-browser")),
}


def in_ci() -> bool:
    """Whether this run is CI's (`CI` set to true, as CI services and .ci/run's caller do)."""
    return os.environ.get("CI", "").strip().lower() in ("1", "true", "yes")


def require_tool(name: str, why: str) -> str:
    """The path of tool `name`; if it is missing, skip the test (fail it under CI).

    `why` says what the test uses it for; it goes into the skip or failure message.
    """
    tool = TOOLS[name]
    found = tool.find()
    if found is None:
        message = f"{tool.what} ('{name}') is not installed, needed to {why}: {tool.install}"
        if in_ci():
            pytest.fail(f"CI: {message} (.ci/run installs it)", pytrace=False)
        pytest.skip(message)
    return found


def needs_tool(name: str, why: str):
    """Decorator form of require_tool, checked when the test runs."""
    def decorate(test):
        @functools.wraps(test)
        def run(*args, **kwargs):
            require_tool(name, why)
            return test(*args, **kwargs)
        return run
    return decorate


def require_module(name: str, why: str):
    """Import module `name` (from the `test` extra); if missing, skip (fail under CI).

    Usable at a test module's top level, like pytest.importorskip.
    """
    try:
        return importlib.import_module(name)
    except ImportError as exc:
        message = (f"Python module '{name}' is not importable ({exc}), needed to {why}: "
                   "pip install -e '.[test]' -c constraints.txt")
        if in_ci():
            pytest.fail(f"CI: {message}", pytrace=False)
        pytest.skip(message, allow_module_level=True)
