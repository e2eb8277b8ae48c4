"""The notebooks' budget (igx_lite.course.budgets): IGX_BUDGET names it, IGX_SMOKE=1 still means smoke, full is the
default, and a value it does not know stops the notebook with a message that names it."""

import pytest

from igx_lite.course.budgets import BUDGETS, budget


def test_full_is_the_budget_when_neither_variable_is_set():
    assert budget({}) == "full"
    assert budget({"IGX_BUDGET": ""}) == "full"
    assert budget({"IGX_SMOKE": "0"}) == "full"


def test_igx_smoke_alone_still_means_the_smoke_budget():
    assert budget({"IGX_SMOKE": "1"}) == "smoke"
    assert budget({"IGX_SMOKE": "1", "IGX_BUDGET": "smoke"}) == "smoke"


@pytest.mark.parametrize("name", BUDGETS)
def test_igx_budget_names_each_budget(name):
    assert budget({"IGX_BUDGET": name}) == name
    assert budget({"IGX_BUDGET": f" {name}\n"}) == name  # as a shell or a .env file may leave it


@pytest.mark.parametrize("value", ["Class", "tiny", "1", "full,class"])
def test_an_unknown_budget_is_refused_with_its_name_and_the_ones_allowed(value):
    with pytest.raises(ValueError, match=rf"IGX_BUDGET = {value!r} is not allowed: expected one of smoke, class, full"):
        budget({"IGX_BUDGET": value})


def test_igx_smoke_and_another_budget_together_are_refused():
    with pytest.raises(ValueError, match="IGX_SMOKE=1 asks for the smoke budget and IGX_BUDGET = 'class'"):
        budget({"IGX_SMOKE": "1", "IGX_BUDGET": "class"})


def test_the_budget_is_read_from_the_environment_by_default(monkeypatch):
    monkeypatch.delenv("IGX_SMOKE", raising=False)
    monkeypatch.setenv("IGX_BUDGET", "class")
    assert budget() == "class"
