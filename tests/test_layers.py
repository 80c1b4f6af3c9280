"""The layers of sb3_mets (scripts/layers.py; docs/architecture.md): each module imports only its own
layer or those below, the env layer imports nothing else of sb3_mets, and no two files import each other."""

from __future__ import annotations

import importlib.util
import pathlib

import pytest

_SPEC = importlib.util.spec_from_file_location("layers", pathlib.Path(__file__).parent.parent / "scripts" / "layers.py")
layers = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(layers)


@pytest.fixture(scope="module")
def graph():
    return layers.imports(layers.modules())


def test_no_module_imports_a_layer_above_its_own(graph):
    assert layers.violations(graph) == []


def test_there_are_no_import_cycles(graph):
    assert layers.cycles(graph) == []


def test_the_checks_find_what_they_look_for():
    fake = {
        "sb3_mets.envs.core": {"sb3_mets.algos"},  # the env layer reaching up
        "sb3_mets.runs.evaluation.flights": {"sb3_mets.cli"},  # the library importing the CLI layer
        "sb3_mets.common.a": {"sb3_mets.common.b"},
        "sb3_mets.common.b": {"sb3_mets.common.a"},  # a cycle within a layer
    }
    assert len(layers.violations(fake)) == 2
    assert layers.cycles(fake) == [["sb3_mets.common.a", "sb3_mets.common.b"]]


def test_every_module_has_a_layer_and_the_import_finder_sees_function_level_imports(graph):
    assert {layers.layer_of(m) for m in graph} == set(range(len(layers.LAYERS)))
    assert "sb3_mets.runs.evaluation.flights" in graph["sb3_mets.runs.training.callbacks"]  # imported inside a method


def test_the_standard_library_is_imported_at_the_top(tmp_path):
    assert layers.standard_library_in_functions(layers.modules()) == []
    planted = tmp_path / "planted.py"
    planted.write_text("import os\n\n\ndef f():\n    import json\n    from collections import deque\n    import torch\n")
    found = layers.standard_library_in_functions({"sb3_mets.planted": planted})
    assert found == ["sb3_mets.planted:5 imports json", "sb3_mets.planted:6 imports collections"]
