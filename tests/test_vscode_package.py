"""The VS Code extension as users install it: CI packages editors/vscode with @vscode/vsce (.ci/run) and the
.vsix must hold what package.json promises: the TextMate grammars, the language configurations, the client
(extension.js) and the client's library (vscode-languageclient, which extension.js requires)."""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path

import pytest
from helpers import ROOT

EXTENSION = ROOT / "editors" / "vscode"


def vsix_problems(vsix: Path) -> list[str]:
    """What the package lacks, in words (empty: it holds everything package.json names)."""
    with zipfile.ZipFile(vsix) as z:
        names = set(z.namelist())
        packaged = json.loads(z.read("extension/package.json")) if "extension/package.json" in names else None
    if packaged is None:
        return ["no extension/package.json"]
    ours = json.loads((EXTENSION / "package.json").read_text(encoding="utf-8"))
    problems = []
    if packaged["contributes"] != ours["contributes"] or packaged["version"] != ours["version"]:
        problems.append("its package.json is not editors/vscode/package.json")
    wanted = {"main": ours["main"]}
    wanted |= {f"grammar {g['language']}": g["path"] for g in ours["contributes"]["grammars"]}
    wanted |= {f"language configuration of {lang['id']}": lang["configuration"]
               for lang in ours["contributes"]["languages"]}
    for what, path in wanted.items():
        if "extension/" + path.removeprefix("./") not in names:
            problems.append(f"no {what} ({path})")
    for dependency in ours["dependencies"]:
        if f"extension/node_modules/{dependency}/package.json" not in names:
            problems.append(f"the client's library {dependency} is not bundled")
    if "extension/node_modules/vscode-languageclient/node.js" not in names:  # require("vscode-languageclient/node")
        problems.append("vscode-languageclient/node, which extension.js requires, is missing")
    if any(n.startswith("extension/tests/") for n in names):
        problems.append("the grammars' tests are packaged (.vscodeignore)")
    return problems


def test_ci_packages_the_extension_with_vsce_and_checks_it():
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert "@vscode/vsce@" in ci and " package " in ci and "npm install --omit=dev" in ci
    assert "AMARLC_VSIX=" in ci  # the package this file checks
    assert "tests/**" in (EXTENSION / ".vscodeignore").read_text(encoding="utf-8").split()


def test_the_vsix_holds_the_grammars_the_language_configuration_and_the_client():
    path = os.environ.get("AMARLC_VSIX")
    if not path:
        pytest.skip("no packaged extension (.ci/run sets AMARLC_VSIX after `vsce package` where npm is available)")
    assert vsix_problems(Path(path)) == []


def test_the_check_finds_what_a_package_lacks(tmp_path):
    """The check itself: a package without a grammar, the map's configuration and the client's library fails."""
    vsix = tmp_path / "bad.vsix"
    with zipfile.ZipFile(vsix, "w") as z:
        z.writestr("extension/package.json", (EXTENSION / "package.json").read_text(encoding="utf-8"))
        for name in ("extension.js", "language-configuration.json", "syntaxes/mission.tmLanguage.json",
                     "syntaxes/domain.tmLanguage.json"):
            z.write(EXTENSION / name, "extension/" + name)
    problems = vsix_problems(vsix)
    assert "no grammar amarl-map (./syntaxes/map.tmLanguage.json)" in problems
    assert "no language configuration of amarl-map (./language-configuration-map.json)" in problems
    assert "the client's library vscode-languageclient is not bundled" in problems
