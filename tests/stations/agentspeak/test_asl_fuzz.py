"""Random programs never crash the interpreter: failures become -!g events or warnings."""

from __future__ import annotations

import os
import re

from hypothesis import given, settings
from hypothesis import strategies as st

from stations.agentspeak import MultiAgentSystem, compile_source

PY_ERRORS = re.compile(r"\b(TypeError|AttributeError|NameError|KeyError|IndexError|ValueError|RecursionError|"
                       r"AssertionError|UnboundLocalError|ZeroDivisionError|StopIteration|RuntimeError)\b")
preds = st.sampled_from(["p", "q", "r"])
args = st.sampled_from(["1", "2", "X", "Y", "_", "a", '"s"', "[1,X]", "[H|T]", "X+1", "f(X)"])
lits = st.builds(lambda f, a: f"{f}({a})", preds, args)
formulas = st.one_of(
    st.builds(lambda k, l: k + l, st.sampled_from(["!", "!!", "?", "+", "-", "-+", "+>"]), lits),
    st.builds(lambda a, b: f".print({a}, {b})", args, args),
    st.sampled_from([".fail", "X = 1", "X > Y", "Y = X * 2", ".wait(1)", ".my_name(N)",
                     ".findall(X, p(X), L)", ".count(q(_), C)", ".succeed_goal(p(_))", ".fail_goal(q(_))",
                     ".drop_intention(r(_))", ".drop_desire(p(1))", "act(X)", "nav(X)",
                     ".send(other, tell, p(1))", ".send(other, askOne, q(X), A)", ".send(nobody, tell, x)",
                     ".member(X, [1,2])", ".length([1,2], X)", ".nth(0, [a], X)"]),
)
blocks = st.lists(formulas, min_size=1, max_size=3).map("; ".join)
bodies = st.lists(st.one_of(formulas,
                            blocks.map(lambda b: f"if (X == 1) {{ {b} }} else {{ {b} }}"),
                            blocks.map(lambda b: f"for (.member(Z, [1,2])) {{ {b} }}")),
                  min_size=1, max_size=5).map("; ".join)
contexts = st.sampled_from(["", " : true", " : p(X)", " : not q(_)", " : X > 1", " : p(X) & q(Y)", " : r(_) | p(1)"])
triggers = st.builds(lambda k, l: k + l, st.sampled_from(["+!", "-!", "+", "-", "+?"]), lits)
plans = st.builds(lambda t, c, b, atomic: ("@a[atomic] " if atomic else "") + f"{t}{c} <- {b}.",
                  triggers, contexts, bodies, st.booleans())
programs = st.builds(lambda ps, gs, bs: "\n".join(bs + gs + ps), st.lists(plans, max_size=6),
                     st.lists(lits.map(lambda l: f"!{l}."), min_size=1, max_size=3),
                     st.lists(st.builds(lambda f, a: f"{f}({a}).", preds, st.sampled_from(["1", "2", "a"])), max_size=3))


@settings(max_examples=int(os.environ.get("ASL_FUZZ_EXAMPLES", "120")), deadline=None)
@given(programs)
def test_random_programs_run_without_crashing(src: str) -> None:
    lines: list[str] = []
    mas = MultiAgentSystem(out=lines.append, warn=lines.append)
    mas.add_agent("fuzz", compile_source(src, "fuzz.asl"))
    mas.add_agent("other", compile_source("q(5).\n+p(X) <- .print(got, X).", "other.asl"))
    mas.run(max_cycles=3000)
    for line in lines:  # an interpreter bug would surface as a Python exception turned into a failure
        assert not PY_ERRORS.search(line), (src, line)
