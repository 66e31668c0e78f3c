"""Sphinx extension: show the paper's equation numbers.

An equation labelled ``eqNN`` (for instance ``:label: eq49``) is numbered NN, so that
the displayed number and every ``{eq}`` citation read "(49)" as in the paper.  Labels of
any other form are numbered after the paper's last equation, in order of appearance.
Sphinx's own numbering (a serial number per build) is kept for those.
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
        number = int(match.group(1)) if match else 100 + self.env.new_serialno("eqno")
        self.equations[labelid] = (docname, number)


def setup(app):
    app.add_domain(PaperMathDomain, override=True)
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
