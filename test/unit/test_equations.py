"""docs/equations.md names, for each equation of the technical report, the one function
that computes it: every function named there exists, its docstring cites the
equations of its row, and every equation of the report is in the table (computed or
not, with the reason), once."""
import importlib
import os
import re

import pytest

DOC = os.path.join(os.path.dirname(__file__), "..", "..", "docs", "equations.md")
# the report's equation numbers: (1)-(46), plus (23.1) (the report numbers two equations 3)
REPORT_EQUATIONS = {str(n) for n in range(1, 47)} | {"23.1"}


def _tables():
    """{'Computed': [(eqs, function)], 'Not computed': [(eqs, reason)]} from the doc."""
    tables, section = {}, None
    with open(DOC) as fh:
        for line in fh:
            if line.startswith("## "):
                section = line[3:].strip()
                tables[section] = []
            elif section and line.startswith("|") and not line.startswith("| ---"):
                cells = [c.strip() for c in line.strip().strip("|").split("|")]
                if cells[0] == "Eqs.":
                    continue
                tables[section].append(([e.strip() for e in cells[0].split(",")], cells[-1]))
    return tables


def _resolve(name):
    module, _, attr = name.strip("`").partition(":")
    obj = importlib.import_module(module)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj


def _cited(doc):
    """Equation numbers a docstring cites: (n), and every n of (a)-(b)."""
    cited = set(re.findall(r"\((\d+(?:\.\d+)?)\)", doc))
    for a, b in re.findall(r"\((\d+)\)-\((\d+)\)", doc):
        cited |= {str(n) for n in range(int(a), int(b) + 1)}
    return cited


COMPUTED = _tables()["Computed"]


def test_every_report_equation_is_in_the_tables_once():
    tables = _tables()
    listed = [e for rows in tables.values() for eqs, _ in rows for e in eqs]
    assert sorted(listed) == sorted(set(listed)), "an equation is listed twice"
    assert set(listed) == REPORT_EQUATIONS


@pytest.mark.parametrize("eqs,name", COMPUTED, ids=[n for _, n in COMPUTED])
def test_the_named_function_exists_and_cites_its_equations(eqs, name):
    func = _resolve(name)
    assert callable(func)
    missing = set(eqs) - _cited(func.__doc__ or "")
    assert not missing, "%s's docstring does not cite eqs. %s" % (name, sorted(missing))
