"""Tokenizer for AgentSpeak (Jason dialect); every token carries its line and column."""

from __future__ import annotations

from dataclasses import dataclass

from stations.agentspeak.errors import Diagnostic, Location

# Longest first, so "=.." wins over "=" and "==" over "=".
PUNCT = sorted(
    ["=..", "\\==", ":-", "<-", "!!", "-+", "+>", "<=", ">=", "==", "**",
     "(", ")", "[", "]", "{", "}", ",", ";", ":", "!", "?", "+", "-", "*", "/",
     "<", ">", "=", "&", "|", "~", "@", "^"],
    key=len, reverse=True,
)
PUNCT_BY_FIRST: dict[str, list[str]] = {}
for _p in PUNCT:
    PUNCT_BY_FIRST.setdefault(_p[0], []).append(_p)

ESCAPES = {"n": "\n", "t": "\t", "r": "\r", '"': '"', "\\": "\\", "'": "'"}


@dataclass(slots=True)
class Token:
    """kind is one of atom, var, num, str, ia, punct, end, eof; value is the text or the number."""

    kind: str
    value: object
    line: int
    col: int
    length: int
    space_before: bool = False

    def __repr__(self) -> str:
        return f"{self.kind}:{self.value!r}@{self.line}:{self.col}"


def _ident_char(c: str) -> bool:
    return c.isalnum() or c == "_"


def tokenize(text: str, file: str, diagnostics: list[Diagnostic]) -> list[Token]:
    """All tokens of ``text`` ending with an eof token; lexical errors go to ``diagnostics``."""
    lines = text.split("\n")
    toks: list[Token] = []
    i = 0
    n = len(text)
    line = 1
    line_start = 0
    space = True

    def loc(pos: int, ln: int, ls: int) -> Location:
        return Location(file, ln, pos - ls + 1, lines[ln - 1] if ln - 1 < len(lines) else "")

    while i < n:
        c = text[i]
        if c == "\n":
            i += 1
            line += 1
            line_start = i
            space = True
            continue
        if c in " \t\r\f\v":
            i += 1
            space = True
            continue
        if c == "/" and i + 1 < n and text[i + 1] == "/":
            while i < n and text[i] != "\n":
                i += 1
            space = True
            continue
        if c == "/" and i + 1 < n and text[i + 1] == "*":
            start, sl, sls = i, line, line_start
            i += 2
            while i < n and not (text[i] == "*" and i + 1 < n and text[i + 1] == "/"):
                if text[i] == "\n":
                    line += 1
                    line_start = i + 1
                i += 1
            if i >= n:
                diagnostics.append(Diagnostic(loc(start, sl, sls), "unterminated comment", 2))
                break
            i += 2
            space = True
            continue
        col = i - line_start + 1
        if c.isalpha() or c == "_":
            j = i + 1
            while j < n and _ident_char(text[j]):
                j += 1
            word = text[i:j]
            kind = "var" if (c.isupper() or c == "_") else "atom"
            toks.append(Token(kind, word, line, col, j - i, space))
            i = j
            space = False
            continue
        if c.isdigit():
            j = i
            while j < n and text[j].isdigit():
                j += 1
            is_float = False
            if j + 1 < n and text[j] == "." and text[j + 1].isdigit():
                is_float = True
                j += 1
                while j < n and text[j].isdigit():
                    j += 1
            if j < n and text[j] in "eE":
                k = j + 1
                if k < n and text[k] in "+-":
                    k += 1
                if k < n and text[k].isdigit():
                    is_float = True
                    j = k
                    while j < n and text[j].isdigit():
                        j += 1
            s = text[i:j]
            toks.append(Token("num", float(s) if is_float else int(s), line, col, j - i, space))
            i = j
            space = False
            continue
        if c == '"' or c == "'":
            quote = c
            j = i + 1
            buf = []
            ok = False
            while j < n:
                d = text[j]
                if d == "\\" and j + 1 < n:
                    buf.append(ESCAPES.get(text[j + 1], text[j + 1]))
                    j += 2
                    continue
                if d == "\n":
                    break
                if d == quote:
                    ok = True
                    break
                buf.append(d)
                j += 1
            if not ok:
                diagnostics.append(Diagnostic(loc(i, line, line_start), "unterminated string", max(1, j - i)))
                i = j
                continue
            # as in Jason, 'single quotes' make an atom, "double quotes" a string
            toks.append(Token("str" if quote == '"' else "atom", "".join(buf), line, col, j + 1 - i, space))
            i = j + 1
            space = False
            continue
        if c == ".":
            if i + 1 < n and (text[i + 1].isalpha()) and text[i + 1].islower():
                j = i + 1
                while j < n and (_ident_char(text[j]) or (text[j] == "." and j + 1 < n and text[j + 1].isalpha())):
                    j += 1
                toks.append(Token("ia", text[i:j], line, col, j - i, space))
                i = j
                space = False
                continue
            toks.append(Token("end", ".", line, col, 1, space))
            i += 1
            space = False
            continue
        for p in PUNCT_BY_FIRST.get(c, ()):
            if text.startswith(p, i):
                toks.append(Token("punct", p, line, col, len(p), space))
                i += len(p)
                space = False
                break
        else:
            diagnostics.append(Diagnostic(loc(i, line, line_start), f"unexpected character {c!r}", 1))
            i += 1
            space = True
    toks.append(Token("eof", None, line, i - line_start + 1, 1, True))
    return toks
