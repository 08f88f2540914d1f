"""Recipes: a blend as a weighted sum of terms of clips A and B (METHOD.md step 6).

A recipe is either a preset id (``eq9`` .. ``eq13``, the paper's five) or an expression such
as ``A.top + B.rest - mean``, read by a small tokenizer and recursive-descent parser (the text
is never run as Python). Grammar::

    expr   := term (('+' | '-') term)*
    term   := factor ('*' factor)*
    factor := ('+' | '-') factor | NUMBER | NAME | '(' expr ')'

NUMBER is decimal or scientific (``1``, ``0.5``, ``.5``, ``1.``, ``2e-1``). NAME is one of
``A``, ``A.top``, ``A.rest``, ``B``, ``B.top``, ``B.rest``, ``mean``, in any letter case
(``a.TOP`` is ``A.top``). Whitespace is allowed anywhere between tokens. Every part of the
expression is either a number or a motion (a weighted sum of terms): a product may hold at most
one motion, numbers and motions cannot be added to each other, and the whole must be a motion,
so ``(1 - 0.5)*A`` is fine but ``A + 1`` and ``A * B`` are errors. Parentheses distribute
(``0.5*(A + B)`` is ``0.5*A + 0.5*B``) and weights of the same term add up.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from collections.abc import Callable

import numpy as np

from ..method.analysis import Analysis
from ..errors import PcaBlendError

# Term names in canonical order. X.top is eq. (3) of clip X, X.rest eq. (4), mean is mu.
TERMS = ("A", "A.top", "A.rest", "B", "B.top", "B.rest", "mean")
_TERM_BY_LOWER = {name.lower(): name for name in TERMS}

# METHOD.md step 6, the paper's equations (9)-(13).
PRESETS: dict[str, str] = {
    "eq9": "A + B",
    "eq10": "A + B.rest - mean",
    "eq11": "A.top + B.rest - mean",
    "eq12": "A.rest - mean + B",
    "eq13": "A.rest - mean + B.top",
}

PRESET_DESCRIPTIONS: dict[str, str] = {
    "eq9": "neither clip: A + B literally, exaggerated, may break joints",
    "eq10": "A, with B's fine detail",
    "eq11": "A, with B's fine detail",
    "eq12": "B, with A's fine detail",
    "eq13": "B, with A's fine detail",
}


def _format_weight(weight: float) -> str:
    """Shortest text that reads back as the same float; whole numbers without '.0'."""
    if weight.is_integer() and abs(weight) < 1e15:
        return str(int(weight))
    return repr(weight)


@dataclass(frozen=True)
class Recipe:
    """A blend recipe: term name -> weight, zero weights dropped, terms in canonical order."""

    name: str  # preset id ('eq11') or 'custom'
    text: str  # the expression as given, or the preset's formula
    coefficients: dict[str, float]

    def __post_init__(self) -> None:
        unknown = [term for term in self.coefficients if term not in TERMS]
        if unknown:
            raise PcaBlendError(
                f"recipe {_quoted(self.name)}: unknown term {unknown[0]!r}; terms are {', '.join(TERMS)}"
            )
        given = self.coefficients
        weights = {term: float(given[term]) for term in TERMS if term in given}
        if not all(math.isfinite(w) for w in weights.values()):
            raise PcaBlendError(f"recipe {_quoted(self.name)}: every weight must be a finite number")
        weights = {term: w for term, w in weights.items() if w != 0.0}
        if not weights:
            raise PcaBlendError(
                f"recipe {_quoted(self.name)}: it needs at least one term with a non-zero weight"
            )
        object.__setattr__(self, "coefficients", weights)

    @property
    def terms(self) -> tuple[str, ...]:
        """The term names the recipe uses, canonical order."""
        return tuple(self.coefficients)

    def formula(self) -> str:
        """The recipe as canonical text, e.g. 'A.top + B.rest - mean' (parses back to itself)."""
        parts = []
        for term, weight in self.coefficients.items():
            body = term if abs(weight) == 1.0 else f"{_format_weight(abs(weight))}*{term}"
            if not parts:
                parts.append(f"-{body}" if weight < 0 else body)
            else:
                parts.append(f"{'-' if weight < 0 else '+'} {body}")
        return " ".join(parts)


# --- tokenizer ---------------------------------------------------------------------------

_NUMBER = re.compile(r"(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
# Dots belong to names, so 'B.rst' or 'A.' is one (unknown) name rather than a stray '.'.
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z0-9_]*)*")
_OPERATORS = "+-*()"
# The longest recipe and the deepest nesting read (a sum of terms takes a few dozen
# characters and a level or two); each '(' and each sign opens a level. The parser recurses
# three calls a level, so the limit keeps it far from Python's recursion limit.
MAX_RECIPE_CHARACTERS = 10_000
MAX_RECIPE_DEPTH = 100
# Characters of the recipe shown either side of an error's column, and of a text or a token
# quoted whole in a message: an error stays within 300 characters whatever the recipe.
CONTEXT_CHARACTERS = 50
QUOTED_CHARACTERS = 40


@dataclass(frozen=True)
class _Token:
    kind: str  # 'number', 'name', 'op' or 'end'
    text: str
    column: int  # 1-based position of the first character in the recipe text


def _quoted(text: str) -> str:
    """The text in quotes, or its length and its start when it is long."""
    if len(text) <= QUOTED_CHARACTERS:
        return repr(text)
    return f"of {len(text):,} characters ({text[:QUOTED_CHARACTERS]!r}…)"


def _word(text: str) -> str:
    """A token in quotes, cut when long (a name can run for thousands of characters)."""
    return repr(text) if len(text) <= QUOTED_CHARACTERS else f"{text[:QUOTED_CHARACTERS]!r}… ({len(text):,} characters)"


def _fail(text: str, message: str, column: int) -> PcaBlendError:
    """An error naming the column, with the text around it and a caret under the offending
    character (at most CONTEXT_CHARACTERS either side, cut ends marked '…')."""
    start = max(0, column - 1 - CONTEXT_CHARACTERS)
    end = min(len(text), column + CONTEXT_CHARACTERS)
    before = ("…" if start > 0 else "") + text[start : column - 1]
    window = before + text[column - 1 : end] + ("…" if end < len(text) else "")
    shown = "".join(ch if ch == "\t" or not ch.isspace() else " " for ch in window)
    # Copy tabs into the caret line so the caret stays under its character.
    pad = "".join("\t" if ch == "\t" else " " for ch in before)
    # A long text is not repeated in the first line: the window shows where it fails.
    where = repr(text) if len(text) <= QUOTED_CHARACTERS else f"of {len(text):,} characters"
    return PcaBlendError(f"recipe {where}: {message} at column {column}\n  {shown}\n  {pad}^")


def _tokenize(text: str) -> list[_Token]:
    tokens = []
    position = 0
    while position < len(text):
        char = text[position]
        column = position + 1
        if char.isspace():
            position += 1
            continue
        if text.startswith("**", position):
            raise _fail(text, "unexpected '**' (there are no powers)", column)
        if char in _OPERATORS:
            tokens.append(_Token("op", char, column))
            position += 1
            continue
        match = _NUMBER.match(text, position) or _NAME.match(text, position)
        if match is None:
            raise _fail(text, f"unexpected character {char!r}", column)
        kind = "number" if char.isdigit() or char == "." else "name"
        tokens.append(_Token(kind, match.group(), column))
        position = match.end()
    tokens.append(_Token("end", "", len(text) + 1))
    return tokens


# --- parser ------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Value:
    """A parsed part: a number (weights is None) or a motion (term -> weight)."""

    column: int  # where the part starts, for messages
    number: float = 0.0
    weights: dict[str, float] | None = None

    @property
    def is_motion(self) -> bool:
        return self.weights is not None

    def scaled(self, factor: float, column: int) -> _Value:
        if self.weights is None:
            return _Value(column, number=self.number * factor)
        return _Value(column, weights={t: w * factor for t, w in self.weights.items()})


class _Parser:
    def __init__(self, text: str) -> None:
        self.text = text
        self.tokens = _tokenize(text)
        self.position = 0
        self.depth = 0  # levels open: '(' and signs whose operand is being read

    def peek(self) -> _Token:
        return self.tokens[self.position]

    def take(self) -> _Token:
        token = self.tokens[self.position]
        self.position += 1
        return token

    def error(self, message: str, column: int) -> PcaBlendError:
        return _fail(self.text, message, column)

    def parse(self) -> dict[str, float]:
        value = self.expr()
        token = self.peek()
        if token.kind != "end":
            if token.text == ")":
                raise self.error("unmatched ')'", token.column)
            raise self.error(f"missing operator before {_word(token.text)}", token.column)
        if not value.is_motion:
            raise self.error("a number alone is not a motion", value.column)
        return value.weights

    def expr(self) -> _Value:
        value = self.term()
        while self.peek().text in ("+", "-") and self.peek().kind == "op":
            sign = -1.0 if self.take().text == "-" else 1.0
            value = self.add(value, self.term(), sign)
        return value

    def add(self, left: _Value, right: _Value, sign: float) -> _Value:
        if left.is_motion != right.is_motion:
            number = right if left.is_motion else left
            raise self.error("a number alone is not a motion", number.column)
        if not left.is_motion:
            return _Value(left.column, number=left.number + sign * right.number)
        weights = dict(left.weights)
        for term, weight in right.weights.items():
            weights[term] = weights.get(term, 0.0) + sign * weight
        return _Value(left.column, weights=weights)

    def term(self) -> _Value:
        value = self.factor()
        while self.peek().text == "*" and self.peek().kind == "op":
            star = self.take()
            right = self.factor()
            if value.is_motion and right.is_motion:
                raise self.error("cannot multiply two motion terms", star.column)
            if value.is_motion:
                value = value.scaled(right.number, value.column)
            else:
                value = right.scaled(value.number, value.column)
        return value

    def open_level(self, token: _Token) -> None:
        """Count a level before recursing into it: past MAX_RECIPE_DEPTH is an error, never
        Python's RecursionError."""
        self.depth += 1
        if self.depth > MAX_RECIPE_DEPTH:
            raise self.error(f"nested more than {MAX_RECIPE_DEPTH} levels deep (each '(' and each sign "
                             "opens one)", token.column)

    def factor(self) -> _Value:
        token = self.take()
        if token.kind == "number":
            number = float(token.text)
            if not math.isfinite(number):
                raise self.error(f"number {_word(token.text)} is too large", token.column)
            return _Value(token.column, number=number)
        if token.kind == "name":
            term = _TERM_BY_LOWER.get(token.text.lower())
            if term is None:
                raise self.error(f"unknown name {_word(token.text)}", token.column)
            return _Value(token.column, weights={term: 1.0})
        if token.text in ("+", "-"):
            self.open_level(token)
            value = self.factor()
            self.depth -= 1
            return value.scaled(-1.0 if token.text == "-" else 1.0, token.column)
        if token.text == "(":
            self.open_level(token)
            value = self.expr()
            self.depth -= 1
            if self.peek().kind == "end":
                raise self.error("unclosed parenthesis", token.column)
            closing = self.take()
            if closing.text != ")":
                raise self.error(f"missing operator or ')' before {_word(closing.text)}", closing.column)
            return _Value(token.column, number=value.number, weights=value.weights)
        if token.kind == "end":
            previous = self.tokens[self.position - 2]
            if previous.text == "(":
                raise self.error("unclosed parenthesis", previous.column)
            raise self.error(f"trailing {_word(previous.text)}", previous.column)
        raise self.error(f"unexpected {_word(token.text)}", token.column)


def parse_recipe(text: str) -> Recipe:
    """A preset id (case and surrounding spaces ignored) or an expression of terms, as a Recipe.

    Raises PcaBlendError naming the column of the offending character.
    """
    if not isinstance(text, str):
        raise PcaBlendError(f"a recipe must be text, got {type(text).__name__}")
    if len(text) > MAX_RECIPE_CHARACTERS:
        raise PcaBlendError(f"recipe {_quoted(text)} is too long: pca_blend reads recipes of at most "
                            f"{MAX_RECIPE_CHARACTERS:,} characters")
    preset = text.strip().lower()
    if preset in PRESETS:
        return Recipe(preset, PRESETS[preset], _parse_expression(PRESETS[preset]))
    return Recipe("custom", text, _parse_expression(text))


def _parse_expression(text: str) -> dict[str, float]:
    if not text.strip():
        raise PcaBlendError(
            f"recipe is empty: give a preset ({', '.join(PRESETS)}) or a sum of terms such as "
            f"'A.top + B.rest - mean' (terms: {', '.join(TERMS)})"
        )
    weights = _Parser(text).parse()
    if not all(math.isfinite(w) for w in weights.values()):
        raise PcaBlendError(f"recipe {_quoted(text)}: a weight is too large to be a number")
    if all(w == 0.0 for w in weights.values()):
        raise PcaBlendError(f"recipe {_quoted(text)}: the terms cancel out, nothing is left to blend")
    return weights


def evaluate_recipe(
    recipe: Recipe, analysis: Analysis, a: np.ndarray, b: np.ndarray, n_components: int
) -> np.ndarray:
    """The blend, frame by frame: sum of weight * term over the recipe's terms.

    ``a`` and ``b`` are (F, K) rotation channels with the same frame count F; only the terms
    the recipe uses are computed. Returns (F, K).
    """
    n = analysis.check_n(n_components)
    count = analysis.channel_count
    clips = {}
    for label, values in (("A", a), ("B", b)):
        array = np.asarray(values, dtype=float)
        if array.ndim != 2 or array.shape[1] != count:
            raise PcaBlendError(
                f"clip {label} must have shape (frame_count, {count}) to match the analysis, "
                f"got shape {array.shape}"
            )
        clips[label] = array
    if clips["A"].shape[0] != clips["B"].shape[0]:
        raise PcaBlendError(
            f"a recipe adds the clips frame by frame, so they need the same frame count: "
            f"A has {clips['A'].shape[0]} frames, B has {clips['B'].shape[0]}"
        )
    terms: dict[str, Callable[[], np.ndarray]] = {
        "A": lambda: clips["A"],
        "A.top": lambda: analysis.top(clips["A"], n),  # eq. (3)
        "A.rest": lambda: analysis.rest(clips["A"], n),  # eq. (4)
        "B": lambda: clips["B"],
        "B.top": lambda: analysis.top(clips["B"], n),
        "B.rest": lambda: analysis.rest(clips["B"], n),
        "mean": lambda: analysis.mean,  # broadcasts to every frame
    }
    result = np.zeros(clips["A"].shape)
    for term, weight in recipe.coefficients.items():
        value = terms[term]()
        result += value if weight == 1.0 else weight * value
    return result
