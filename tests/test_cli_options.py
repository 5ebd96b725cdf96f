"""The CLI's shared option builders and typed converters (derive/cliopts.py, derive/usage.py) and
the result objects the commands print (derive/studies/simulation.py)."""

from __future__ import annotations

import argparse
import pickle

import numpy as np
import pytest

from derive.cli import _build_parser, main
from derive.cliopts import shown_default
from derive.usage import Given, UsageError, int_in, number, number_pair


def _actions():
    p = _build_parser()
    for a in p._actions:
        if isinstance(a, argparse._SubParsersAction):
            for name, sp in a.choices.items():
                for act in sp._actions:
                    yield name, act


def test_every_typed_default_is_a_value_its_option_accepts():
    """The default --help shows, typed back in, gives the default itself (one source per default)."""
    checked = 0
    for name, act in _actions():
        if act.type is None or act.default in (None, argparse.SUPPRESS):
            continue
        assert not isinstance(act.default, str), (name, act.option_strings, "a default kept as text")
        back = act.type(shown_default(act.default))
        assert back == act.default and type(float(back) if isinstance(back, float) else back) is type(
            float(act.default) if isinstance(act.default, float) else act.default
        ), (name, act.option_strings, back, act.default)
        checked += 1
    assert checked >= 25


@pytest.mark.parametrize(
    ("convert", "text", "message"),
    [
        (int_in("--runs", 1, 10), "0", "--runs must be in 1 ... 10, got 0"),
        (int_in("--seed", 0), "x", "--seed must be an integer, got 'x'"),
        (number("--dt", positive=True), "0", "--dt must be a finite number > 0, got '0'"),
        (number("--T", nonneg=True), "nan", "--T must be a finite number >= 0, got 'nan'"),
        (number("--margin", positive=True, at_least=1.0), "0.5", "--margin must be >= 1, got '0.5'"),
        (number_pair("--t-step"), "3,2", "--t-step: expected lo,hi with lo <= hi, got '3,2'"),
        (number_pair("--t-step"), "1", "--t-step: expected two numbers lo,hi, got '1'"),
    ],
)
def test_converters_refuse_with_the_options_one_line(convert, text, message):
    with pytest.raises(UsageError) as exc:
        convert(text)
    assert str(exc.value) == message


@pytest.mark.parametrize("text", ["0.25", "5", "1e-3", "-2.5"])
def test_a_given_number_keeps_its_text_and_pickles_as_a_plain_float(text):
    v = number("--x")(text)
    assert isinstance(v, Given) and v.text == text and float(v) == float(text) and repr(v) == repr(float(text))
    back = pickle.loads(pickle.dumps(v))
    assert type(back) is float and back == float(text)


@pytest.mark.parametrize("n", [1, 2])
def test_simulate_report_states_the_runs_own_numbers(tmp_path, capsys, n):
    """The printed report (SimulationRun.render) gives the CSV's row count and, per joint, the
    largest steady-state |e| that the written CSV itself shows."""
    out = tmp_path / "run.csv"
    T = 0.4
    assert main(["simulate", "--n", str(n), "--engine", "python", "--T", str(T), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    rows = np.genfromtxt(out, delimiter=",", names=True)
    assert f"({rows.size} rows; engine python" in text
    table = text.splitlines()
    head = next(i for i, ln in enumerate(table) if ln.lstrip().startswith("joint"))
    window = next(ln for ln in table if ln.startswith("steady state t in ["))
    a, b = (float(x) for x in window.split("[")[1].split("]")[0].split(","))
    mask = (rows["t"] >= a - 1e-12) & (rows["t"] <= b + 1e-12)
    for j in range(n):
        cells = table[head + 1 + j].split()
        e = rows[f"q_d{j + 1}"] - rows[f"q{j + 1}"]
        assert int(cells[0]) == j + 1
        assert cells[1] == f"{np.max(np.abs(e[mask])):.3g}"  # printed to 3 significant digits
