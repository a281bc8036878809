"""Parser: every error kind with its location, all errors reported, parse -> print -> parse."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stations.agentspeak import AslSyntaxError, Struct, atom, check_program, parse_program, parse_term
from stations.agentspeak.ast import program_text
from stations.agentspeak.parser import MAX_ERRORS

BAD = [
    # (source, line, col, message fragment)
    ("p(1) $ q.", 1, 6, "unexpected character '$'"),
    ('ok.\nq("abc).', 2, 3, "unterminated string"),
    ("ok.\n/* never closed", 2, 1, "unterminated comment"),
    ("p(1)\nq(2).", 2, 1, "expected '.' at the end of a belief, found 'q'"),
    ("p(1, 2.", 1, 7, "expected ')' to close the argument list"),
    ("p([1, 2).", 1, 8, "expected ']' to close the list"),
    ("+!1 <- x.", 1, 3, "expected a literal in the triggering event, found number 1"),
    ("<- x.", 1, 1, "a plan needs a triggering event"),
    ("g : c <- x.", 1, 1, "a plan's triggering event must start with '+' or '-'"),
    ("+!g <- else { x }.", 1, 8, "'else' without a matching 'if'"),
    ("@ +!z.", 1, 3, "expected a plan label or '[' after '@'"),
    ("+!g <- .print(", 1, 15, "found end of file"),
    # at the end of file the error points just after the last token, on its line
    ("ok.\nx :- y\n\n", 2, 7, "expected '.' at the end of a rule, found end of file"),
    ("p(1)[a", 1, 7, "expected ']' to close the annotations, found end of file"),
    ("p(1)[a | f(x)].", 1, 8, "the tail of annotations must be a variable or a list"),
    ("+!g <- if x { y }.", 1, 11, "expected '(' after 'if'"),
    ("+!g <- while (x) y.", 1, 18, "expected '{' to open a block"),
    ("+!g <- if (x) { y .", 1, 19, "expected '}' to close the block"),
    ("+!g : <- x.", 1, 7, "expected a term, found '<-'"),
    ("+!g <- !1.", 1, 9, "expected a literal after '!'"),
    ("!g(.", 1, 4, "expected a term, found '.'"),
    ("action : p <- f.", 1, 8, "expected the action-rule's name after 'action'"),
    ("action a : p <- 3.", 1, 17, "expected a function call or +/- literal in the action-rule body"),
    ("p(X) :- .", 1, 9, "expected a term, found '.'"),
    ("+b <- x = .", 1, 11, "expected a term"),
    ("+!g <- .print(a) .print(b).", 1, 18, "expected ';' or '.' after a body formula, found '.print' (missing ';'?)"),
]


@pytest.mark.parametrize("src, line, col, fragment", BAD)
def test_error_location(src: str, line: int, col: int, fragment: str) -> None:
    diags = check_program(src, "bad.asl")
    assert diags, src
    d = diags[0]
    assert (d.loc.file, d.loc.line, d.loc.col) == ("bad.asl", line, col), d.format()
    assert fragment in d.message
    text = d.format()
    head, shown, carets = text.split("\n")
    assert head.startswith(f"bad.asl:{line}:{col}: error: ")
    assert shown.strip() == src.split("\n")[line - 1].strip()
    assert carets.index("^") - 2 == col - 1  # the caret sits under the culprit


def test_all_errors_of_a_file_are_reported() -> None:
    src = "p(1.\nok(1).\n+!g : <- x.\nq(2).\n+!h <- if (x) { .print(a) .\nr(X) :- .\n@ +!z.\n"
    diags = check_program(src, "many.asl")
    assert [d.loc.line for d in diags] == [1, 3, 5, 6, 7]
    with pytest.raises(AslSyntaxError) as exc:
        parse_program(src, "many.asl")
    assert len(exc.value.diagnostics) == 5
    assert "many.asl:3:7" in str(exc.value)


def test_errors_are_capped() -> None:
    src = "\n".join("p(." for _ in range(50))
    assert len(check_program(src, "x.asl")) == MAX_ERRORS


def test_a_lexical_error_is_not_echoed_by_the_parser() -> None:
    diags = check_program('q("abc).\n+!g <- x.\n', "x.asl")
    assert [d.message for d in diags] == ["unterminated string"]


def test_jason_syntax_accepted() -> None:
    prog = parse_program("""
        b([a, b | T]).
        ~raining.
        p(X) :- q(X) & not r(X) | s(X).
        !start.
        action nav(R, F, T) : at(R, F) & INT(canMov, R, F, T) <- mvExec(R, F, T); mvEff(); +moved; -at(R, F).
        @l[atomic] +!start : true <- !!g; ?b(_); +>c; -+d(1); if (x) { a } elif (y) { b } else { c };
            while (z < 3) { .wait(1) }; for (.member(M, [1, 2])) { .print(M) }; .wait({+e(X)}, 10).
        -!start[error(E)] <- .print(E).
        +?q(1).
        -?q(_).
    """, "ok.asl")
    assert len(prog.plans) == 4 and len(prog.rules) == 1 and len(prog.beliefs) == 2
    assert prog.actions[0].precondition.args[1].functor == "INT"  # the paper's INT(...) reads literally


# -- round trip ---------------------------------------------------------------------------------

KEYWORDS = {"not", "div", "mod", "if", "elif", "else", "while", "for", "action", "true", "false"}
atom_names = st.from_regex(r"[a-z][a-zA-Z0-9_]{0,6}", fullmatch=True).filter(lambda s: s not in KEYWORDS)
var_names = st.from_regex(r"[A-Z][a-zA-Z0-9_]{0,4}", fullmatch=True)
strings = st.text(alphabet=st.characters(min_codepoint=32, max_codepoint=126) | st.sampled_from("\n\t\"\\é"), max_size=8)
numbers = st.integers(-10**6, 10**6) | st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)


def terms(depth: int = 2):
    base = st.one_of(numbers, strings, atom_names.map(atom), var_names.map(lambda n: f"${n}"))
    if depth == 0:
        return base
    sub = terms(depth - 1)
    return st.one_of(
        base,
        st.builds(lambda f, a, n, neg: ("struct", f, a, n, neg), atom_names, st.lists(sub, max_size=3),
                  st.lists(sub, max_size=2), st.booleans()),
        st.lists(sub, max_size=3).map(lambda xs: ("list", xs)),
    )


def text_of(t) -> str:
    """Source text for a generated term (variables are "$Name" placeholders)."""
    from stations.agentspeak.terms import format_number, quote_string
    if isinstance(t, str):
        return t[1:] if t.startswith("$") and len(t) > 1 and t[1].isupper() and t[1:].isidentifier() else quote_string(t)
    if isinstance(t, (int, float)):
        return format_number(t)
    if isinstance(t, Struct):
        return t.functor
    if t[0] == "list":
        return "[" + ",".join(text_of(x) for x in t[1]) + "]"
    _, f, args, annots, neg = t
    s = ("~" if neg else "") + f
    if args:
        s += "(" + ",".join(text_of(a) for a in args) + ")"
    if annots:
        s += "[" + ",".join(text_of(a) for a in annots) + "]"
    return s


literals = st.builds(lambda f, a, n, neg: ("struct", f, a, n, neg), atom_names, st.lists(terms(), max_size=3),
                     st.lists(terms(1), max_size=2), st.booleans())
contexts = st.lists(literals, min_size=0, max_size=3)
bodies = st.lists(st.tuples(st.sampled_from(["!", "!!", "?", "+", "+>", "-", "-+", ""]), literals), max_size=4)


@st.composite
def programs(draw) -> str:
    lines = []
    for lit in draw(st.lists(literals, max_size=3)):
        lines.append(text_of(lit) + ".")
    for head, body in draw(st.lists(st.tuples(literals, contexts), max_size=2)):
        if body:
            lines.append(text_of(head) + " :- " + " & ".join(text_of(b) for b in body) + ".")
    for g in draw(st.lists(literals, max_size=2)):
        lines.append("!" + text_of(g) + ".")
    for _ in range(draw(st.integers(0, 3))):
        trig = draw(st.sampled_from(["+", "-", "+!", "-!", "+?", "-?"]))
        head = draw(literals)
        ctx = draw(contexts)
        body = draw(bodies)
        s = trig + text_of(head)
        if ctx:
            s += " : " + " & ".join(("not " if i % 2 else "") + text_of(c) for i, c in enumerate(ctx))
        if body:
            s += " <- " + "; ".join(k + text_of(b) for k, b in body)
        lines.append(s + ".")
    return "\n".join(lines) + "\n"


@settings(max_examples=150, deadline=None)
@given(programs())
def test_parse_print_parse_round_trip(src: str) -> None:
    first = parse_program(src, "gen.asl")
    text = program_text(first)
    second = parse_program(text, "gen2.asl")
    assert program_text(second) == text
    assert [b.literal for b in second.beliefs] == [b.literal for b in first.beliefs] or \
        any(not b.literal.ground for b in first.beliefs)


@settings(max_examples=200, deadline=None)
@given(terms(3))
def test_term_round_trip(t) -> None:
    from stations.agentspeak.terms import to_str
    parsed = parse_term(text_of(t))
    again = parse_term(to_str(parsed))
    assert to_str(again) == to_str(parsed)
    if getattr(parsed, "ground", False) or isinstance(parsed, (int, float, str)):
        assert again == parsed


PIECES = list("abXY_01 .,;:!?+-*/<>=&|~@()[]{}\"'\\\n\t") + ["<-", ":-", "if", "else", "not", "action", ".print"]


@settings(max_examples=400, deadline=None)
@given(st.lists(st.sampled_from(PIECES), max_size=40).map("".join))
def test_any_text_gives_diagnostics_not_crashes(src: str) -> None:
    for d in check_program(src, "fuzz.asl"):
        assert d.loc.line >= 1 and d.loc.col >= 1
        d.format()
