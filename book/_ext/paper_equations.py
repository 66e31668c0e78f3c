"""Sphinx extension: show the paper's equation numbers.

An equation labelled ``eqNN`` (for instance ``:label: eq49``) is numbered NN, so that
the displayed number and every ``{eq}`` citation read "(49)" as in the paper.  Equations
the book adds (any other label) are numbered B1, B2, ... across the book, in the order
Sphinx reads the pages, so that they cannot be mistaken for the paper's.
"""

import re

from sphinx.domains.math import MathDomain
from sphinx.util import logging

logger = logging.getLogger(__name__)
PAPER_LABEL = re.compile(r"^eq(\d+)$")


class PaperMathDomain(MathDomain):
    """The math domain with paper numbers for ``eqNN`` labels."""

    def note_equation(self, docname, labelid, location=None):
        if labelid in self.equations:
            other = self.equations[labelid][0]
            logger.warning("duplicate label of equation %s, other instance in %s", labelid, other,
                           location=location)
        match = PAPER_LABEL.match(labelid)
        if match:
            number = int(match.group(1))
        else:
            # the lowest B number not yet taken in the whole book: env.new_serialno counts per page,
            # and two pages each had a (B1)
            taken = {n for _, n in self.equations.values() if isinstance(n, str)}
            k = 1
            while f"B{k}" in taken:
                k += 1
            number = f"B{k}"
        self.equations[labelid] = (docname, number)


# --- docstrings: a bare "|x|" is an absolute value, not an RST substitution ------------------
_MATH_START = re.compile(r"^(\s*)\.\. math::")
_LITERAL = re.compile(r"(``.*?``|:math:`[^`]*`|`[^`]*`)")


def _escape_bars(line):
    parts = _LITERAL.split(line)
    return "".join(p if i % 2 else re.sub(r"(?<!\\)\|", r"\\|", p) for i, p in enumerate(parts))


def escape_absolute_values(app, what, name, obj, options, lines):
    """Escape "|" outside literals and math blocks so that |x - y| is not read as a substitution."""
    math_indent = None
    for k, line in enumerate(lines):
        indent = len(line) - len(line.lstrip())
        if math_indent is not None:
            if line.strip() and indent <= math_indent:
                math_indent = None
            else:
                continue
        match = _MATH_START.match(line)
        if match:
            math_indent = len(match.group(1))
            continue
        if "|" in line and not re.match(r"\s*(\+[-=+]|\| )", line):  # grid tables, line blocks
            lines[k] = _escape_bars(line)


# --- rotortfe.X (the public alias) resolves to rotortfe.<module>.X, where autodoc put it ------
def _lookup(dotted):
    import importlib

    head, _, attr = dotted.rpartition(".")
    try:
        return getattr(importlib.import_module(head), attr)
    except (ImportError, AttributeError, ValueError):
        return None


def resolve_public_aliases(app, env, node, contnode):
    """Resolve a py reference to an object of the package that autodoc put elsewhere.

    ``rotortfe.march`` (a public alias) links to ``rotortfe.marching.march``; a name written
    relative to the current module (``solve_transfer`` in rotortfe.periodic) is looked up
    there.  An existing object that is not documented (not in ``__all__``) becomes plain text;
    only names that do not exist at all stay errors.
    """
    import types

    if node.get("refdomain") != "py":
        return None
    target = node.get("reftarget", "").lstrip("~.")
    module = node.get("py:module") or ""
    candidates = [target] if target.startswith("rotortfe.") else []
    if module.startswith("rotortfe"):
        candidates.append(f"{module}.{target}")
    for dotted in candidates:
        obj = _lookup(dotted)
        if obj is None:
            continue
        if isinstance(obj, types.ModuleType):
            home = obj.__name__
        else:
            home = f"{getattr(obj, '__module__', '')}.{getattr(obj, '__qualname__', '')}"
        if home and home != node.get("reftarget"):
            found = env.get_domain("py").resolve_xref(env, node["refdoc"], app.builder, node["reftype"], home,
                                                      node, contnode)
            if found is not None:
                return found
        return contnode
    return None


# --- offline pages: no thebe (live code needs a Binder server anyway) ----------------------
def drop_thebe(app, pagename, templatename, context, doctree):
    """Remove sphinx-thebe's scripts: a CDN URL, and a constant declared twice (a JS error)."""
    def is_thebe(js):
        body = getattr(js, "attributes", {}).get("body", "") or ""
        return "THEBE_JS_URL" in body or "thebe" in str(getattr(js, "filename", js) or "")

    if "script_files" in context:
        context["script_files"] = [js for js in context["script_files"] if not is_thebe(js)]


def setup(app):
    app.add_domain(PaperMathDomain, override=True)
    app.connect("html-page-context", drop_thebe, priority=900)
    app.connect("missing-reference", resolve_public_aliases)
    app.connect("autodoc-process-docstring", escape_absolute_values)
    return {"version": "1.0", "parallel_read_safe": True, "parallel_write_safe": True}


# --- the paper's reference numbers -------------------------------------------------------
# references.bib keys start with the paper's number (ref12bramwell1976 is Ref. 12): the
# style "paper" labels every entry with that number and lists the entries in its order.
from pybtex.plugin import register_plugin  # noqa: E402
from pybtex.style.formatting.unsrt import Style as UnsrtStyle  # noqa: E402
from pybtex.style.labels import BaseLabelStyle  # noqa: E402
from pybtex.style.sorting import BaseSortingStyle  # noqa: E402

PAPER_KEY = re.compile(r"^ref(\d+)")


def _paper_number(entry):
    match = PAPER_KEY.match(entry.key)
    return int(match.group(1)) if match else 1000


class PaperLabelStyle(BaseLabelStyle):
    def format_labels(self, sorted_entries):
        for entry in sorted_entries:
            yield str(_paper_number(entry))


class PaperSortingStyle(BaseSortingStyle):
    def sort(self, entries):
        return sorted(entries, key=_paper_number)


class PaperStyle(UnsrtStyle):
    default_label_style = PaperLabelStyle
    default_sorting_style = PaperSortingStyle


register_plugin("pybtex.style.formatting", "paper", PaperStyle)
