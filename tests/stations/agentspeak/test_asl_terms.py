"""Terms, printing, unification, arithmetic and the belief base."""

from __future__ import annotations

import math

import pytest

from stations.agentspeak import Cons, Struct, Var, atom, parse_term, to_str
from stations.agentspeak.beliefs import BeliefBase
from stations.agentspeak.errors import AslEvalError
from stations.agentspeak.terms import ANNOTS_SELF, Expr, format_number, to_print_str
from stations.agentspeak.unify import annots_solutions, evaluate, resolve, undo, unify


def test_atoms_are_interned_and_structs_compare_structurally() -> None:
    assert atom("a") is atom("a")
    assert Struct("p", (1, atom("a"))) == Struct("p", (1, atom("a")))
    assert Struct("p", (1,)) != Struct("p", (1,), neg=True)
    assert hash(Struct("p", (1,), (atom("x"),))) == hash(Struct("p", (1,)))


def test_groundness() -> None:
    assert Struct("p", (1, "s", (2, 3))).ground
    assert not Struct("p", (Var("X"),)).ground
    assert not Struct("p", (Struct("q", (Var("X"),)),)).ground
    assert not Struct("p", (1,), (Var("A"),)).ground


@pytest.mark.parametrize("value, text", [
    (2, "2"), (2.0, "2"), (-3.0, "-3"), (2.5, "2.5"), (0.1, "0.1"), (1e15, "1000000000000000"),
])
def test_numbers_print_as_jason(value, text) -> None:
    assert format_number(value) == text


def test_printing() -> None:
    t = Struct("p", (1, "s\"q", (atom("a"), 2.0), Struct("q", (), (), True)), (Struct("source", (atom("bob"),)),))
    assert to_str(t) == 'p(1,"s\\"q",[a,2],~q)[source(bob)]'
    assert to_print_str("plain") == "plain"
    assert to_str(Cons((1, 2), Var("T"))) == "[1,2|T]"
    assert to_str(Expr("+", Var("X"), 1)) == "(X+1)"


def test_unify_binds_and_undoes() -> None:
    X, Y = Var("X"), Var("Y")
    s: dict = {}
    trail: list = []
    assert unify(Struct("f", (X, 2)), Struct("f", (1, Y)), s, trail)
    assert resolve(X, s) == 1 and resolve(Y, s) == 2
    undo(s, trail, 0)
    assert s == {}
    assert not unify(Struct("f", (1,)), Struct("f", (2,)), s, trail)
    assert not unify(Struct("f", (1,)), Struct("g", (1,)), s, trail)
    assert not unify(atom("a"), "a", s, trail)  # an atom is not a string


def test_unify_shared_variables() -> None:
    X, Y = Var("X"), Var("Y")
    s: dict = {}
    assert unify(Struct("f", (X, X)), Struct("f", (Y, 3)), s, [])
    assert resolve(Y, s) == 3
    assert not unify(Struct("f", (X, X)), Struct("f", (1, 2)), {}, [])


def test_unify_lists_and_partial_lists() -> None:
    H, T, A = Var("H"), Var("T"), Var("A")
    s: dict = {}
    assert unify(Cons((H,), T), (1, 2, 3), s, [])
    assert resolve(H, s) == 1 and resolve(T, s) == (2, 3)
    s = {}
    assert unify(Cons((1, A), T), Cons((1, 2, 3), ()), s, [])
    assert resolve(A, s) == 2 and resolve(T, s) == (3,)
    assert not unify(Cons((1, 2), T), (1,), {}, [])
    p = parse_term("[a,b|T]")
    assert type(p) is Cons and p.items == (atom("a"), atom("b")) and type(p.tail) is Var
    assert parse_term("[a|[b,c]]") == (atom("a"), atom("b"), atom("c"))


def test_annotations_match_as_subset() -> None:
    src = Struct("source", (atom("bob"),))
    belief = Struct("p", (1,), (atom("a"), src))
    A = Var("A")
    assert unify(Struct("p", (1,)), belief, {}, [])
    assert unify(Struct("p", (1,), (atom("a"),)), belief, {}, [])
    assert not unify(Struct("p", (1,), (atom("z"),)), belief, {}, [])
    assert not unify(belief, Struct("p", (1,)), {}, [])
    s: dict = {}
    sols = []
    for _ in annots_solutions((A,), belief.annots, s, []):
        sols.append(resolve(A, s))
    assert sols == [atom("a"), src]


def test_arithmetic() -> None:
    X = Var("X")
    s = {X: 7}
    assert evaluate(Expr("div", X, 2), s) == 3
    assert evaluate(Expr("div", -7, 2), s) == -3   # truncates like Jason (Java)
    assert evaluate(Expr("mod", -7, 2), s) == -1
    assert evaluate(Expr("/", X, 2), s) == 3.5
    assert evaluate(Expr("**", 2, 10), s) == 1024
    assert evaluate(Expr("-", X, None), s) == -7
    with pytest.raises(AslEvalError):
        evaluate(Expr("+", Var("U"), 1), {})
    # Jason computes in doubles: 1/0 is Infinity, 0/0 and 7 mod 0 NaN; only div by 0 fails
    assert evaluate(Expr("/", 1, 0), {}) == math.inf and evaluate(Expr("/", -1, 0), {}) == -math.inf
    assert math.isnan(evaluate(Expr("/", 0, 0), {})) and math.isnan(evaluate(Expr("mod", 7, 0), {}))
    assert math.isnan(evaluate(Expr("**", -8, 0.5), {})) and evaluate(Expr("**", 0, -1), {}) == math.inf
    assert evaluate(Expr("div", 7.5, 2), {}) == 3 and evaluate(Expr("mod", 7, -2), {}) == 1
    with pytest.raises(AslEvalError):
        evaluate(Expr("div", 7, 0), {})
    assert format_number(math.inf) == "Infinity" and format_number(-math.inf) == "-Infinity"
    assert format_number(math.nan) == "NaN"
    assert resolve(Struct("p", (Expr("+", X, 1),)), s) == Struct("p", (8,))


def _b(f, *args, annots=ANNOTS_SELF):
    return Struct(f, tuple(args), annots)


def test_belief_base_order_and_merge() -> None:
    bb = BeliefBase()
    for i in (1, 2, 3):
        assert bb.add(_b("b", i), at_end=True) is not None
    bb.add(_b("b", 0))            # +b: front
    bb.add(_b("b", 4), at_end=True)  # +>b: end
    assert [x.args[0] for x in bb.candidates(("b", 1, False))] == [0, 1, 2, 3, 4]
    assert bb.add(_b("b", 2)) is None  # already there: nothing to announce
    bob = (Struct("source", (atom("bob"),)),)
    added = bb.add(_b("b", 2, annots=bob))
    assert added is not None and added.annots == bob
    removed = bb.remove_exact(_b("b", 2), ANNOTS_SELF)
    assert removed is not None and bb.get_ground(("b", 1, False), (2,)).annots == bob  # one source left
    assert bb.remove_exact(_b("b", 2), bob) is not None
    assert bb.get_ground(("b", 1, False), (2,)) is None
    assert len(bb) == 4


def test_first_argument_index_keeps_order() -> None:
    bb = BeliefBase()
    for i in range(100):
        bb.add(_b("at", i % 5, i), at_end=True)
    first = [x.args[1] for x in bb.candidates(("at", 2, False), 3)]
    assert first == [i for i in range(100) if i % 5 == 3]
    bb.add(_b("at", 3, 1000))           # front, after the index exists
    bb.add(_b("at", 3, 2000), at_end=True)
    bb.remove_exact(_b("at", 3, 8), None)
    got = [x.args[1] for x in bb.candidates(("at", 2, False), 3)]
    full = [x.args[1] for x in bb.candidates(("at", 2, False)) if x.args[0] == 3]
    assert got == full and got[0] == 1000 and got[-1] == 2000 and 8 not in got
    assert bb.candidates(("at", 2, False), 99) == []


# -- properties -------------------------------------------------------------------------------

from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

_names = st.sampled_from(["a", "b", "c", "gr1", "k1"])
_vars = [Var(n) for n in "XYZW"]


def _ground(depth: int = 2):
    base = st.one_of(st.integers(-5, 5), st.sampled_from(["s", "t"]), _names.map(atom))
    if depth == 0:
        return base
    sub = _ground(depth - 1)
    return st.one_of(base, st.builds(lambda f, a: Struct(f, tuple(a)), _names, st.lists(sub, max_size=3)),
                     st.lists(sub, max_size=3).map(tuple))


def _abstract(t, draw_bits: list, mapping: dict):
    """Replace some subterms of a ground term by variables (consistently)."""
    if draw_bits and draw_bits.pop():
        for v, val in mapping.items():
            if val == t:
                return v
        if len(mapping) < len(_vars):
            v = _vars[len(mapping)]
            mapping[v] = t
            return v
    if type(t) is Struct and t.args:
        return Struct(t.functor, tuple(_abstract(a, draw_bits, mapping) for a in t.args))
    if type(t) is tuple:
        return tuple(_abstract(a, draw_bits, mapping) for a in t)
    return t


@settings(max_examples=300, deadline=None)
@given(_ground(3), st.lists(st.booleans(), max_size=30))
def test_a_pattern_unifies_with_its_instances(ground, bits) -> None:
    mapping: dict = {}
    pattern = _abstract(ground, list(bits), mapping)
    for a, b in ((pattern, ground), (ground, pattern)):
        s: dict = {}
        trail: list = []
        assert unify(a, b, s, trail)
        assert resolve(pattern, s) == ground
        for v, val in mapping.items():
            assert resolve(v, s) == val
        undo(s, trail, 0)
        assert s == {}


@settings(max_examples=300, deadline=None)
@given(_ground(2), _ground(2))
def test_ground_terms_unify_iff_equal(a, b) -> None:
    assert unify(a, b, {}, []) == (a == b)
    assert parse_term(to_str(a)) == a
