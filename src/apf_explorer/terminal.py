"""What the demo and the mission supervisor write to a terminal, without ROS (issue 17,
item 5): a progress line that fits the terminal's width (refreshed in place, it must
never wrap, or every refresh scrolls), and a summary table that never truncates a value
but wraps long text inside its cell.

The width is :func:`shutil.get_terminal_size`'s (``COLUMNS``, else the terminal's, else
80); a line in place uses one column less than the width, since a terminal that wraps
at the last column would move the cursor to the next line.
"""
import shutil
import textwrap

ELLIPSIS = "..."
MIN_VALUE_WIDTH = 20    # [columns] a table's value column is never narrower than this


def terminal_width(default=80):
    """Columns of the terminal (``COLUMNS`` first; ``default`` when not a terminal)."""
    return shutil.get_terminal_size((default, 24)).columns


def shorten(text, width):
    """``text`` cut to at most ``width`` characters, ending in "..." when cut."""
    if len(text) <= width:
        return text
    if width <= len(ELLIPSIS):
        return text[:max(width, 0)]
    return text[:width - len(ELLIPSIS)] + ELLIPSIS


def progress_line(text, figures, width):
    """One line of at most ``width - 1`` columns: the free ``text`` (a state or status
    line) shortened so that ``figures`` (the numbers, kept whole as long as they fit)
    follow it after two spaces."""
    room = width - 1
    tail = "  " + figures if figures else ""
    if len(tail) > room:               # a very narrow terminal: the numbers, cut
        return shorten(text + tail, room)
    return shorten(text, room - len(tail)) + tail


def table(rows, width=None):
    """Lines of a two-column box table of ``rows`` (key, value; None shown as "-") at
    most ``width`` columns wide (the terminal's when None) where the keys allow: a value
    longer than its column wraps onto more lines of its cell, at spaces where it can and
    inside a word where it must; nothing is cut."""
    width = terminal_width() if width is None else width
    rows = [(str(k), "-" if v is None else str(v)) for k, v in rows]
    key_width = max(len(k) for k, _ in rows)
    longest = max(max(len(line) for line in v.splitlines() or [""]) for _, v in rows)
    # "| key | value |": 7 columns of frame
    value_width = max(MIN_VALUE_WIDTH, min(longest, width - key_width - 7))
    rule = "+-%s-+-%s-+" % ("-" * key_width, "-" * value_width)
    lines = [rule]
    for key, value in rows:
        cell = []
        for paragraph in value.splitlines() or [""]:
            cell += textwrap.wrap(paragraph, value_width, break_on_hyphens=False,
                                  drop_whitespace=True) or [""]
        for i, part in enumerate(cell):
            lines.append("| %s | %s |" % ((key if i == 0 else "").ljust(key_width),
                                          part.ljust(value_width)))
    lines.append(rule)
    return lines
