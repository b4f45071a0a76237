"""The figure registry (epiopt.registry): declarations, discovery, selection, listing order.

References: the names the paper's figures have (Figs. 6-22) and the new figures the
design asks for; for discovery, a folder of scripts written here whose declarations are
known, and a line-based reading of ``experiments/`` that does not use the parser.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from factories import NEW_NAMES, PAPER_NAMES, write_declared

from epiopt import registry as rg
from epiopt.cli import main
from epiopt.errors import EpioptError

REPO = Path(__file__).resolve().parents[1]
EXPERIMENTS = REPO / "experiments"


def test_registry_names_are_the_papers_figures_then_the_new_ones():
    names = rg.figure_names()
    assert names[: len(PAPER_NAMES)] == PAPER_NAMES
    assert NEW_NAMES <= set(names[len(PAPER_NAMES):])
    assert len(names) == len(set(names)), "a figure name is listed twice"
    keys = [fs.key for fs in rg.REGISTRY]
    scripts = [fs.script for fs in rg.REGISTRY]
    assert len(keys) == len(set(keys)) and len(scripts) == len(set(scripts))
    # Shared scripts named by the design.
    assert rg.select(["fig16"]) == rg.select(["fig17"])
    assert rg.select(["fig16"])[0].script == "fig16_circular_experiment.py"
    fig18 = rg.select(["fig19", "fig20", "fig21", "fig22"])
    assert len(fig18) == 1 and fig18[0].script == "fig18_general_experiment.py"
    assert rg.select(["fig18"]) == fig18  # the key is an alias
    assert rg.select(["fig11"])[0].script == "fig11_unknown_radius.py"


def test_select_keeps_registry_order_and_runs_a_shared_script_once():
    chosen = rg.select(["fig22", "fig11", "fig19", "fig11"])
    assert [fs.key for fs in chosen] == ["fig11", "fig18"]
    assert rg.select(None) == list(rg.REGISTRY) == rg.select([])


def test_discovery_reads_declarations_without_importing_and_skips_other_scripts(tmp_path):
    exp = tmp_path / "exp"
    write_declared(exp, "newfig_b.py", "b", order=20)
    write_declared(exp, "newfig_a.py", "a", order=30)
    write_declared(exp, "paperfig.py", "fig99", paper=True, order=99)
    write_declared(exp, "_helper.py", "helper")  # a helper module, never a figure
    (exp / "plain.py").write_text("FIGURES = {'key': 'not-a-declaration'}\nx = 1\n")
    (exp / "notes.txt").write_text("FIGURE = {}\n")
    found = rg.discover(exp)
    # paper figures first, then by "order": b (20) before a (30), not by file name
    assert [fs.script for fs in found] == ["paperfig.py", "newfig_b.py", "newfig_a.py"]
    b = found[1]
    assert b == rg.FigureScript(
        "b", "newfig_b.py", (("b", "a figure in two literals"), ("b_b", "its twin")),
        paper=False, data=(("FAKE_DATA", "some/folder"), (None, "other/folder")), order=20)
    assert found[0].paper is True and found[0].names == ("fig99", "fig99_b")
    assert rg.read_declaration(exp / "plain.py") is None
    assert rg.discover(tmp_path / "none") == ()


@pytest.mark.parametrize("value,why", [
    ("[1, 2]", "must be a dict"),
    ('{"key": "k", "paper": False, "figures": [["k", "d"]]}', "missing field(s) ['order']"),
    ('{"key": "k", "paper": False, "order": 1, "figures": [["k", "d"]], "title": "t"}',
     "unknown field(s) ['title']"),
    ('{"key": "a/b", "paper": False, "order": 1, "figures": [["k", "d"]]}', "folder name"),
    ('{"key": "k", "paper": 1, "order": 1, "figures": [["k", "d"]]}', "True or False"),
    ('{"key": "k", "paper": False, "order": 1.5, "figures": [["k", "d"]]}', "whole number"),
    ('{"key": "k", "paper": False, "order": 1, "figures": []}', "'figures' is empty"),
    ('{"key": "k", "paper": False, "order": 1, "figures": [["k"]]}', "pairs"),
    ('{"key": "k", "paper": False, "order": 1, "figures": [["k", "  "]]}', "description"),
    ('{"key": "k", "paper": False, "order": 1, "figures": [["k", "d"]], "data": [[1, "x"]]}',
     "pairs"),
    ('dict(key="k")', "malformed node"),
    ('{"key": "k", "paper": False, "order": 1, "figures": [["k", "d"]]}\nFIGURE = {}',
     "assigned 2 times"),
    ('{"key": "k", "paper": False, "order": 1, "figures": [["k", "d" ]]', "never closed"),
])
def test_a_malformed_declaration_is_an_error_naming_the_file(tmp_path, value, why, capsys):
    exp = tmp_path / "exp"
    write_declared(exp, "good.py", "good")
    (exp / "broken_fig.py").write_text(f'"""Doc."""\nFIGURE = {value}\n', encoding="utf-8")
    with pytest.raises(EpioptError) as info:
        rg.discover(exp)
    message = str(info.value)
    assert str(exp / "broken_fig.py") in message and why in message
    assert main(["reproduce", "--list", "--experiments", str(exp)]) == 2
    assert "broken_fig.py" in capsys.readouterr().err


def test_a_name_declared_by_two_scripts_is_an_error(tmp_path):
    exp = tmp_path / "exp"
    write_declared(exp, "one.py", "same")
    write_declared(exp, "two.py", "same")
    with pytest.raises(EpioptError, match=r"'same' is declared by both one.py and two.py"):
        rg.discover(exp)


def test_registry_is_every_script_of_experiments_that_declares_one():
    # Independent of the parser: a declaration is a line that starts with "FIGURE = {".
    declaring = {p.name for p in EXPERIMENTS.glob("*.py")
                 if not p.name.startswith("_")
                 and any(ln.startswith("FIGURE = {") for ln in p.read_text().splitlines())}
    assert {fs.script for fs in rg.REGISTRY} == declaring
    assert len(declaring) >= len(PAPER_NAMES) // 2
    assert rg.registry_for() == rg.REGISTRY == rg.registry_for(EXPERIMENTS)


def test_every_script_in_experiments_is_registered():
    registered = {fs.script for fs in rg.REGISTRY}
    scripts = {p.name for p in EXPERIMENTS.glob("*.py") if not p.name.startswith("_")}
    assert scripts <= registered, (
        f"scripts in experiments/ that `epiopt reproduce` does not know: "
        f"{sorted(scripts - registered)}; declare FIGURE in them (see epiopt.registry)")


def test_experiments_dir_is_found_next_to_the_package():
    assert rg.find_experiments_dir() == EXPERIMENTS.resolve()
    with pytest.raises(EpioptError, match="experiments folder not found"):
        rg.find_experiments_dir(REPO / "no-such-folder")


def _installed_elsewhere(tmp_path, monkeypatch):
    """epiopt as a non-editable install sees it: the package in site-packages, no
    experiments/ beside it."""
    import epiopt

    site = tmp_path / "site-packages" / "epiopt"
    site.mkdir(parents=True)
    monkeypatch.setattr(epiopt, "__file__", str(site / "__init__.py"))


def test_a_non_editable_install_finds_the_scripts_of_the_clone_it_runs_in(
        tmp_path, monkeypatch, capsys):
    from epiopt.cli import main

    _installed_elsewhere(tmp_path, monkeypatch)
    monkeypatch.chdir(REPO / "tests")  # anywhere inside a clone
    assert rg.find_experiments_dir() == EXPERIMENTS.resolve()
    assert main(["reproduce", "--list"]) == 0
    cap = capsys.readouterr()
    lines = [ln for ln in cap.out.splitlines() if ln != "new figures:"]
    assert len(lines) == len(rg.figure_names()) and "fig11_unknown_radius.py" in cap.out
    assert "(not yet available)" not in cap.out and cap.err == ""


def test_a_non_editable_install_outside_a_clone_says_where_the_scripts_are(
        tmp_path, monkeypatch, capsys):
    from epiopt.cli import main

    _installed_elsewhere(tmp_path, monkeypatch)
    monkeypatch.chdir(tmp_path)
    with pytest.raises(EpioptError, match="not installed with the package: run epiopt from "
                                          "a clone"):
        rg.find_experiments_dir()
    assert main(["reproduce", "fig11", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "pass --experiments DIR" in err
