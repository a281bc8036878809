"""Recursive-descent parser: tokens -> Program; collects every error (up to a maximum) with its place."""

from __future__ import annotations

from stations.agentspeak import ast
from stations.agentspeak.errors import AslSyntaxError, Diagnostic, Location
from stations.agentspeak.lexer import Token, tokenize
from stations.agentspeak.terms import ANNOT_TAIL, Cons, Expr, PlanTerm, Struct, Term, Var, atom, sort_annots

MAX_ERRORS = 20

REL_OPS = ("<", "<=", ">", ">=", "==", "\\==", "=", "=..")
FORMULA_FUNCTORS = frozenset(REL_OPS) | {"&", "|", "not"}
KEYWORDS = frozenset(["not", "div", "mod", "if", "elif", "else", "while", "for"])


class _ParseError(Exception):
    def __init__(self, diag: Diagnostic) -> None:
        self.diag = diag


class _TooMany(Exception):
    pass


class Parser:
    """Parses one source; ``diagnostics`` collects lexical and syntax errors."""

    def __init__(self, text: str, file: str = "<string>", max_errors: int = MAX_ERRORS) -> None:
        self.file = file
        self.lines = text.split("\n")
        self.diagnostics: list[Diagnostic] = []
        self.max_errors = max_errors
        self.toks = tokenize(text, file, self.diagnostics)
        self.pos = 0
        self.vars: dict[str, Var] = {}

    # -- token helpers -----------------------------------------------------------------------
    @property
    def tok(self) -> Token:
        return self.toks[self.pos]

    def peek(self, k: int = 1) -> Token:
        return self.toks[min(self.pos + k, len(self.toks) - 1)]

    def advance(self) -> Token:
        t = self.toks[self.pos]
        if self.pos < len(self.toks) - 1:
            self.pos += 1
        return t

    def loc(self, t: Token) -> Location:
        text = self.lines[t.line - 1] if 0 < t.line <= len(self.lines) else ""
        return Location(self.file, t.line, t.col, text)

    def error(self, t: Token, message: str) -> _ParseError:
        if t.kind == "eof" and len(self.toks) > 1:
            # point just after the last token (the end of file has no line of its own to show)
            k = len(self.toks) - 1  # the eof token is the last one
            if k > 0:
                prev = self.toks[k - 1]
                text = self.lines[prev.line - 1] if 0 < prev.line <= len(self.lines) else ""
                return _ParseError(Diagnostic(Location(self.file, prev.line, prev.col + prev.length, text),
                                              message, 1))
        return _ParseError(Diagnostic(self.loc(t), message, t.length))

    def describe(self, t: Token) -> str:
        if t.kind == "eof":
            return "end of file"
        if t.kind == "end":
            return "'.'"
        if t.kind == "str":
            return "string"
        if t.kind == "num":
            return f"number {t.value}"
        return f"'{t.value}'"

    def is_p(self, value: str) -> bool:
        t = self.toks[self.pos]
        return t.kind == "punct" and t.value == value

    def expect_p(self, value: str, what: str | None = None) -> Token:
        t = self.tok
        if t.kind == "punct" and t.value == value:
            return self.advance()
        raise self.error(t, f"expected '{value}'{' ' + what if what else ''}, found {self.describe(t)}")

    def expect_end(self, what: str) -> None:
        t = self.tok
        if t.kind == "end":
            self.advance()
            return
        raise self.error(t, f"expected '.' at the end of {what}, found {self.describe(t)}")

    # -- program -----------------------------------------------------------------------------
    def parse_program(self) -> ast.Program:
        prog = ast.Program(self.file)
        lex_lines = {d.loc.line for d in self.diagnostics}
        try:
            while self.tok.kind != "eof":
                start = self.pos
                self.vars = {}
                try:
                    self.clause(prog)
                except _ParseError as e:
                    first_line = self.toks[start].line
                    # an error that follows a lexical error of the same clause is its echo
                    if not any(first_line <= ln <= e.diag.loc.line for ln in lex_lines):
                        self.report(e.diag)
                    self.recover(start)
        except _TooMany:
            pass
        return prog

    def report(self, d: Diagnostic) -> None:
        self.diagnostics.append(d)
        if len(self.diagnostics) >= self.max_errors:
            raise _TooMany()

    def recover(self, start: int) -> None:
        """Resume at the next clause: the first token in column 1 on a later line than the
        clause's start (clauses usually start there), or after the next '.' outside brackets."""
        start_line = self.toks[start].line
        for k in range(start + 1, len(self.toks)):
            t = self.toks[k]
            if t.kind == "eof":
                break
            if t.col == 1 and t.line > start_line:
                # only jump back if no clause-ending '.' at depth 0 comes first
                if self._end_before(start, k) is None:
                    self.pos = k
                    return
                break
        if self.pos == start:
            self.advance()
        depth = 0
        while self.tok.kind != "eof":
            t = self.tok
            if t.col == 1 and t.line > start_line and self.pos > start and depth > 0:
                return
            if t.kind == "punct" and t.value in "([{":
                depth += 1
            elif t.kind == "punct" and t.value in ")]}":
                depth = max(0, depth - 1)
            elif t.kind == "end" and depth == 0:
                self.advance()
                return
            self.advance()

    def _end_before(self, start: int, stop: int) -> int | None:
        depth = 0
        for k in range(start, stop):
            t = self.toks[k]
            if t.kind == "punct" and t.value in "([{":
                depth += 1
            elif t.kind == "punct" and t.value in ")]}":
                depth = max(0, depth - 1)
            elif t.kind == "end" and depth == 0:
                return k
        return None

    def clause(self, prog: ast.Program) -> None:
        t = self.tok
        if t.kind == "punct" and t.value in ("@", "+", "-"):
            prog.plans.append(self.plan())
            return
        if t.kind == "punct" and t.value == "!":
            self.advance()
            lit = self.literal("an initial goal")
            self.expect_end("an initial goal")
            prog.goals.append(ast.GoalDecl(lit, self.loc(t)))
            return
        if t.kind == "atom" and t.value == "action" and (
                self.peek().kind == "atom" or self._functor_var(self.peek(), self.peek(2))):
            prog.actions.append(self.action_rule())
            return
        if t.kind == "punct" and t.value in ("<-", ":"):
            raise self.error(t, f"a plan needs a triggering event before {self.describe(t)}")
        if t.kind == "atom" and t.value == "action" and self.peek().kind == "punct" and self.peek().value in (":", "<-"):
            raise self.error(self.peek(), "expected the action-rule's name after 'action'")
        lit = self.literal("a belief, rule or plan")
        if self.is_p(":-"):
            self.advance()
            body = self.logexpr()
            self.expect_end("a rule")
            prog.rules.append(ast.RuleDecl(lit, body, self.loc(t)))
            return
        if self.is_p("<-") or self.is_p(":"):
            raise self.error(t, "a plan's triggering event must start with '+' or '-'")
        self.expect_end("a belief")
        if not lit.ground:
            pass  # Jason accepts non-ground beliefs; so do we
        prog.beliefs.append(ast.BeliefDecl(lit, self.loc(t)))

    def _functor_var(self, t: Token, nxt: Token) -> bool:
        return t.kind == "var" and nxt.kind == "punct" and nxt.value == "(" and not nxt.space_before

    # -- plans -------------------------------------------------------------------------------
    def plan(self) -> ast.PlanDecl:
        first = self.tok
        label, trig, context, body = self.plan_parts(("end",))
        if body:
            t = self.tok
            if t.kind != "end" and (t.kind in ("ia", "atom", "var") or (t.kind == "punct" and t.value in ("!", "!!", "?", "+", "-", "-+", "+>"))):
                raise self.error(t, f"expected ';' or '.' after a body formula, found {self.describe(t)} (missing ';'?)")
        self.expect_end("a plan")
        return ast.PlanDecl(label, trig, context, body, self.loc(first))

    def trigger(self) -> ast.Trigger:
        t = self.tok
        if not (t.kind == "punct" and t.value in ("+", "-")):
            raise self.error(t, f"expected a triggering event ('+' or '-'), found {self.describe(t)}")
        self.advance()
        typ = "bel"
        if self.is_p("!"):
            self.advance()
            typ = "ach"
        elif self.is_p("?"):
            self.advance()
            typ = "test"
        nt = self.tok
        if not (nt.kind in ("atom", "var") or (nt.kind == "punct" and nt.value == "~")):
            raise self.error(nt, f"expected a literal in the triggering event, found {self.describe(nt)}")
        lit = self.literal("a triggering event")
        return ast.Trigger(t.value, typ, lit, self.loc(t))

    def body(self, enders: tuple) -> list:
        items = [self.formula()]
        while self.is_p(";"):
            self.advance()
            t = self.tok
            if t.kind in enders or (t.kind == "punct" and t.value in enders):
                break  # a trailing ';'
            items.append(self.formula())
        return items

    def block(self) -> list:
        self.expect_p("{", "to open a block")
        if self.is_p("}"):
            self.advance()
            return []
        items = self.body(("}",))
        self.expect_p("}", "to close the block")
        return items

    def paren_cond(self, what: str) -> Term:
        self.expect_p("(", f"after '{what}'")
        c = self.logexpr()
        self.expect_p(")", f"to close the '{what}' condition")
        return c

    def formula(self):
        t = self.tok
        loc = self.loc(t)
        if t.kind == "atom" and t.value == "if":
            self.advance()
            branches = [(self.paren_cond("if"), self.block())]
            else_body = None
            while True:
                n = self.tok
                if n.kind == "atom" and n.value == "elif":
                    self.advance()
                    branches.append((self.paren_cond("elif"), self.block()))
                elif n.kind == "atom" and n.value == "else":
                    self.advance()
                    if self.tok.kind == "atom" and self.tok.value == "if":
                        else_body = [self.formula()]
                    else:
                        else_body = self.block()
                    break
                else:
                    break
            return ast.If(branches, else_body, loc)
        if t.kind == "atom" and t.value in ("elif", "else"):
            raise self.error(t, f"'{t.value}' without a matching 'if'")
        if t.kind == "atom" and t.value == "while":
            self.advance()
            return ast.While(self.paren_cond("while"), self.block(), loc)
        if t.kind == "atom" and t.value == "for":
            self.advance()
            return ast.For(self.paren_cond("for"), self.block(), loc)
        if t.kind == "punct" and t.value in ("!", "!!", "?", "+", "+>", "-", "-+"):
            self.advance()
            op = t.value
            nt = self.tok
            # Jason's ++b / --b (the event a new intention) and +<b (as +b), written without a space
            if op in ("+", "-") and nt.kind == "punct" and not nt.space_before and \
                    (nt.value == op or (op == "+" and nt.value == "<")):
                op += nt.value
                self.advance()
                nt = self.tok
            if not (nt.kind in ("atom", "var") or (nt.kind == "punct" and nt.value == "~")):
                raise self.error(nt, f"expected a literal after '{t.value}', found {self.describe(nt)}")
            if nt.kind == "var" and not self._functor_var(nt, self.peek()):
                self.advance()
                return ast.Formula(op, self.var(nt), loc)
            return ast.Formula(op, self.literal(f"'{op}'"), loc)
        term = self.logexpr()
        if type(term) is Struct and term.functor not in FORMULA_FUNCTORS:
            kind = "ia" if term.functor.startswith(".") else "action"
            return ast.Formula(kind, term, loc)
        if type(term) is Struct:
            return ast.Formula("expr", term, loc)
        if type(term) is Var:
            return ast.Formula("expr", term, loc)
        raise self.error(t, f"expected a body formula, found {self.describe(t)}")

    # -- action rules ------------------------------------------------------------------------
    def action_rule(self) -> ast.ActionDecl:
        first = self.advance()  # 'action'
        head = self.literal("an action-rule head")
        pre = None
        if self.is_p(":"):
            self.advance()
            pre = self.logexpr()
        steps = []
        if self.is_p("<-"):
            self.advance()
            while True:
                t = self.tok
                if t.kind == "punct" and t.value in ("+", "-"):
                    self.advance()
                    steps.append(ast.ActionStep(t.value, self.literal("an action-rule effect"), self.loc(t)))
                else:
                    if t.kind not in ("atom", "var"):
                        raise self.error(t, f"expected a function call or +/- literal in the action-rule body, found {self.describe(t)}")
                    steps.append(ast.ActionStep("call", self.literal("an action-rule function"), self.loc(t)))
                if not self.is_p(";"):
                    break
                self.advance()
        self.expect_end("an action-rule")
        return ast.ActionDecl(head, pre, steps, self.loc(first))

    # -- terms -------------------------------------------------------------------------------
    def var(self, t: Token) -> Var:
        name = t.value
        if name == "_":
            return Var("_")
        v = self.vars.get(name)
        if v is None:
            v = self.vars[name] = Var(name)
        return v

    def literal(self, what: str) -> Struct:
        t = self.tok
        neg = False
        if t.kind == "punct" and t.value == "~":
            self.advance()
            neg = True
            t = self.tok
        if t.kind == "atom" and t.value not in KEYWORDS:
            pass
        elif self._functor_var(t, self.peek()):
            pass
        else:
            raise self.error(t, f"expected a literal in {what}, found {self.describe(t)}")
        self.advance()
        args: tuple = ()
        if self.is_p("(") and not self.tok.space_before:
            self.advance()
            args = tuple(self.arglist(")"))
        annots: tuple = ()
        if self.is_p("[") and not self.tok.space_before:
            self.advance()
            annots = self.annot_list()
        if not args and not annots and not neg:
            if t.kind == "atom":
                return atom(t.value)
        return Struct(t.value, args, annots, neg)

    def arglist(self, close: str) -> list:
        if self.is_p(close):
            self.advance()
            return []
        items = [self.logexpr()]
        while self.is_p(","):
            self.advance()
            items.append(self.logexpr())
        self.expect_p(close, "to close the argument list" if close == ")" else "to close the annotations")
        return items

    def annot_list(self) -> tuple:
        """``[a, b]`` or ``[a, b | T]`` after a literal: a set, kept in Jason's order."""
        if self.is_p("]"):
            self.advance()
            return ()
        if self.is_p("|"):  # p[|T]: all the annotations in T
            bar = self.advance()
            tail = self.logand()
            if type(tail) is not Var:
                raise self.error(bar, "the tail of annotations must be a variable or a list")
            self.expect_p("]", "to close the annotations")
            return (Struct(ANNOT_TAIL, (tail,)),)
        # '|' separates the tail, as in a list; a disjunction needs parentheses
        items = [self.logand()]
        while self.is_p(","):
            self.advance()
            items.append(self.logand())
        tail = None
        if self.is_p("|"):
            bar = self.advance()
            tail = self.logand()
            if type(tail) is tuple:
                items.extend(tail)
                tail = None
            elif type(tail) is not Var:
                raise self.error(bar, "the tail of annotations must be a variable or a list")
        self.expect_p("]", "to close the annotations")
        annots = sort_annots(tuple(items))
        if tail is not None:
            annots = annots + (Struct(ANNOT_TAIL, (tail,)),)
        return annots

    def logexpr(self) -> Term:
        left = self.logand()
        while self.is_p("|"):
            self.advance()
            left = Struct("|", (left, self.logand()))
        return left

    def logand(self) -> Term:
        left = self.lognot()
        while self.is_p("&"):
            self.advance()
            left = Struct("&", (left, self.lognot()))
        return left

    def lognot(self) -> Term:
        t = self.tok
        if t.kind == "atom" and t.value == "not":
            self.advance()
            return Struct("not", (self.lognot(),))
        return self.relexpr()

    def relexpr(self) -> Term:
        left = self.arith()
        t = self.tok
        if t.kind == "punct" and t.value in REL_OPS:
            self.advance()
            right = self.arith()
            return Struct(t.value, (left, right))
        return left

    def arith(self) -> Term:
        left = self.mul()
        while True:
            t = self.tok
            if t.kind == "punct" and t.value in ("+", "-"):
                self.advance()
                left = Expr(t.value, left, self.mul())
            else:
                return left

    def mul(self) -> Term:
        left = self.power()
        while True:
            t = self.tok
            if (t.kind == "punct" and t.value in ("*", "/")) or (t.kind == "atom" and t.value in ("div", "mod")):
                self.advance()
                left = Expr(t.value, left, self.power())
            else:
                return left

    def power(self) -> Term:
        base = self.unary()
        if self.is_p("**"):
            self.advance()
            return Expr("**", base, self.power())
        return base

    def unary(self) -> Term:
        t = self.tok
        if t.kind == "punct" and t.value == "-":
            self.advance()
            n = self.tok
            if n.kind == "num" and not n.space_before:
                self.advance()
                return -n.value
            return Expr("-", self.unary(), None)
        if t.kind == "punct" and t.value == "+":
            self.advance()
            return self.unary()
        return self.primary()

    def primary(self) -> Term:
        t = self.tok
        k = t.kind
        if k == "num":
            self.advance()
            return t.value
        if k == "str":
            self.advance()
            return t.value
        if k == "var":
            if self._functor_var(t, self.peek()):
                return self.literal("a term")
            self.advance()
            return self.var(t)
        if k == "atom":
            if t.value in KEYWORDS:
                raise self.error(t, f"unexpected keyword '{t.value}'")
            return self.literal("a term")
        if k == "ia":
            self.advance()
            args: tuple = ()
            if self.is_p("(") and not self.tok.space_before:
                self.advance()
                args = tuple(self.arglist(")"))
            return Struct(t.value, args)
        if k == "punct":
            v = t.value
            if v == "~":
                return self.literal("a term")
            if v == "(":
                self.advance()
                e = self.logexpr()
                self.expect_p(")", "to close the parenthesis")
                return e
            if v == "[":
                return self.list_term()
            if v == "{":
                return self.plan_term()
        raise self.error(t, f"expected a term, found {self.describe(t)}")

    def list_term(self) -> Term:
        self.advance()
        if self.is_p("]"):
            self.advance()
            return ()
        # '|' separates the tail here; a disjunction inside a list needs parentheses
        items = [self.logand()]
        while self.is_p(","):
            self.advance()
            items.append(self.logand())
        tail = None
        if self.is_p("|"):
            self.advance()
            tail = self.logexpr()
        self.expect_p("]", "to close the list")
        if tail is None:
            return tuple(items)
        if type(tail) is tuple:
            return tuple(items) + tail
        if type(tail) is Cons:
            return Cons(tuple(items) + tail.items, tail.tail)
        return Cons(tuple(items), tail)

    def plan_parts(self, body_end: tuple[str, ...]) -> tuple:
        """`[@label] trigger [: context] [<- body]`, shared by plan clauses and `{...}` plan terms."""
        label = None
        if self.is_p("@"):
            self.advance()
            lt = self.tok
            if lt.kind == "punct" and lt.value == "[":
                # an anonymous label, @[atomic]: Jason makes up a unique name, we keep none
                self.advance()
                label = Struct(ast.ANON_LABEL, (), self.annot_list())
            elif lt.kind != "atom":
                raise self.error(lt, f"expected a plan label or '[' after '@', found {self.describe(lt)}")
            else:
                label = self.literal("a plan label")
        trig = self.trigger()
        context = None
        if self.is_p(":"):
            self.advance()
            context = self.logexpr()
        body: list = []
        if self.is_p("<-"):
            self.advance()
            body = self.body(body_end)
        return label, trig, context, body

    def plan_term(self) -> PlanTerm:
        first = self.advance()  # '{'
        label, trig, context, body = self.plan_parts(("}",))
        self.expect_p("}", "to close the plan term")
        p = ast.PlanDecl(label, trig, context, body, self.loc(first))
        text = ast.plan_text(p)[:-1]
        p.text = text
        return PlanTerm(p, "{" + text + "}")


def parse_program(text: str, file: str = "<string>", max_errors: int = MAX_ERRORS) -> ast.Program:
    """Parse a whole .asl source; raises AslSyntaxError listing every error found."""
    p = Parser(text, file, max_errors)
    prog = p.parse_program()
    if p.diagnostics:
        raise AslSyntaxError(sorted(p.diagnostics, key=lambda d: (d.loc.line, d.loc.col))[:max_errors])
    return prog


def check_program(text: str, file: str = "<string>", max_errors: int = MAX_ERRORS) -> list[Diagnostic]:
    """Every diagnostic of a source (empty when it parses)."""
    p = Parser(text, file, max_errors)
    p.parse_program()
    return sorted(p.diagnostics, key=lambda d: (d.loc.line, d.loc.col))[:max_errors]


def parse_term(text: str, file: str = "<term>") -> Term:
    """One term (or formula), e.g. a message content travelling as text."""
    p = Parser(text, file)
    try:
        t = p.logexpr()
        if p.tok.kind == "end":
            p.advance()
        if p.tok.kind != "eof":
            raise p.error(p.tok, f"unexpected {p.describe(p.tok)} after the term")
    except _ParseError as e:
        p.diagnostics.append(e.diag)
    if p.diagnostics:
        raise AslSyntaxError(p.diagnostics)
    return t


def parse_plans(text: str, file: str = "<plan>") -> list[ast.PlanDecl]:
    """Plans given as text (tellHow); other declarations are an error."""
    prog = parse_program(text, file)
    if prog.beliefs or prog.rules or prog.goals or prog.actions:
        raise AslSyntaxError([Diagnostic(Location(file, 1, 1, text.split("\n")[0]), "expected only plans")])
    return prog.plans


def lint_program(prog: ast.Program, known_internal_actions) -> list[Diagnostic]:
    """Warnings for a parsed program: internal actions nobody defines (a typo, or one that
    Python code must register before the agent runs)."""
    out: list[Diagnostic] = []

    def visit_term(t, loc: Location, exact: bool = False) -> None:
        # ``exact``: the term starts at ``loc`` (a body formula); else loc is the enclosing formula's
        if type(t) is Struct:
            if t.functor.startswith(".") and t.functor not in known_internal_actions:
                out.append(Diagnostic(loc, f"unknown internal action {t.functor} (unless Python code registers it)",
                                      len(t.functor) if exact else 1, "warning"))
            for a in t.args:
                visit_term(a, loc)
        elif type(t) is tuple:
            for a in t:
                visit_term(a, loc)
        elif type(t) is PlanTerm and t.plan.body:
            visit_body(t.plan.body)

    def visit_body(body: list) -> None:
        for f in body:
            if f.kind == "if":
                for c, b in f.branches:
                    visit_term(c, f.loc)
                    visit_body(b)
                if f.else_body:
                    visit_body(f.else_body)
            elif f.kind in ("while", "for"):
                visit_term(f.cond, f.loc)
                visit_body(f.body)
            else:
                visit_term(f.term, f.loc, f.kind == "ia")

    for p in prog.plans:
        if p.context is not None:
            visit_term(p.context, p.loc)
        visit_body(p.body)
    for r in prog.rules:
        visit_term(r.body, r.loc)
    for a in prog.actions:
        if a.precondition is not None:
            visit_term(a.precondition, a.loc)
    return out
