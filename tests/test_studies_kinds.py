"""Scenario kinds of the sweep engine: the library knows ``robot``; the paper's kind is
declared as an entry point (``flexctrl.scenarios`` in pyproject.toml) and loaded when a
spec names it, so the library never imports the paper to run a study of it."""

from __future__ import annotations

import subprocess
import sys

import pytest

from flexctrl.errors import InputError
from flexctrl.studies import kinds


def test_a_paper_spec_loads_the_paper_kind_through_its_entry_point():
    # in a fresh process: nothing has imported flexctrl.paper before the spec asks for it
    code = ("import sys, flexctrl; from flexctrl.studies import load_spec; "
            "assert 'flexctrl.paper' not in sys.modules; "
            "spec = load_spec('push'); print(spec.kind.name, len(spec.runs()))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out[0] == "paper" and int(out[1]) > 0


def test_an_unknown_scenario_lists_the_declared_ones():
    with pytest.raises(InputError, match=r"unknown scenario 'nope'; the scenarios are "
                                         r"paper, robot"):
        kinds.kind_of("nope")


def test_an_entry_point_that_is_not_a_kind_of_its_name_is_refused(monkeypatch):
    class Fake:
        name, value = "fake", "os:sep"

        def load(self):
            return "not a kind"

    monkeypatch.setattr(kinds, "_entry_points", lambda: {"fake": Fake()})
    with pytest.raises(InputError, match="'os:sep' of scenario 'fake' is not a ScenarioKind"):
        kinds.kind_of("fake")
