"""Render a ranked table (rows x configurations) as LaTeX (booktabs), Markdown or CSV with the same numbers."""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass, field

from reports.stats import rank_marks

LATEX_SPECIAL = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_",
                 "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}"}


def latex_escape(text: str) -> str:
    return "".join(LATEX_SPECIAL.get(ch, ch) for ch in text)


@dataclass
class Row:
    label: str
    values: list[float]  # one per column (NaN: no data)
    higher_is_better: bool
    decimals: int = 3
    intervals: list[tuple[float, float]] | None = None  # (low, high) per column
    unit: str = ""
    column_decimals: list[int] | None = None  # per column, where columns hold different quantities


@dataclass
class Table:
    title: str
    columns: list[str]
    rows: list[Row]
    caption: str = ""
    notes: list[str] = field(default_factory=list)
    row_header: str = "Metric"
    arrows: bool = True  # append the better direction to each row label
    ranked: bool = True  # bold best / underline second across a row's columns (off where columns differ in kind)

    def marks(self) -> list[list[str]]:
        if not self.ranked:
            return [[""] * len(self.columns) for _ in self.rows]
        return [rank_marks(r.values, r.higher_is_better, r.decimals) for r in self.rows]


def _num(v: float, d: int) -> str:
    return "n/a" if v is None or math.isnan(v) else f"{v:.{d}f}"


def _cell_text(row: Row, j: int) -> str:
    d = row.column_decimals[j] if row.column_decimals else row.decimals
    text = _num(row.values[j], d)
    if row.intervals is not None:
        lo, hi = row.intervals[j]
        if not (math.isnan(lo) or math.isnan(hi)):
            text += f" [{lo:.{d}f}, {hi:.{d}f}]"
    return text


def _arrow(row: Row, latex: bool, show: bool = True) -> str:
    if not show:
        return ""
    if latex:
        return r"$\uparrow$" if row.higher_is_better else r"$\downarrow$"
    return "↑" if row.higher_is_better else "↓"


def to_latex(t: Table) -> str:
    marks = t.marks()
    lines = [r"\begin{table}[t]", r"\centering", rf"\caption{{{latex_escape(t.caption or t.title)}}}",
             r"\begin{tabular}{@{}l" + "r" * len(t.columns) + "@{}}", r"\toprule",
             " & ".join([rf"\textbf{{{latex_escape(t.row_header)}}}"] + [rf"\textbf{{{latex_escape(c)}}}" for c in t.columns])
             + r" \\",
             r"\midrule"]
    for row, m in zip(t.rows, marks):
        cells = []
        for j in range(len(t.columns)):
            text = latex_escape(_cell_text(row, j))
            cells.append(rf"\textbf{{{text}}}" if m[j] == "best" else rf"\underline{{{text}}}" if m[j] == "second"
                         else text)
        unit = f" [{latex_escape(row.unit)}]" if row.unit else ""
        lines.append(" & ".join([f"{latex_escape(row.label)}{unit} {_arrow(row, True, t.arrows)}".rstrip()] + cells)
                     + r" \\")
    lines += [r"\bottomrule", r"\end{tabular}"]
    for note in t.notes:
        lines.append(rf"\par\footnotesize {latex_escape(note)}")
    lines.append(r"\end{table}")
    return "\n".join(lines) + "\n"


def to_markdown(t: Table) -> str:
    marks = t.marks()
    out = [f"**{t.title}**", "", f"| {t.row_header} | " + " | ".join(t.columns) + " |", "|---|" + "---|" * len(t.columns)]
    for row, m in zip(t.rows, marks):
        cells = []
        for j in range(len(t.columns)):
            text = _cell_text(row, j)
            cells.append(f"**{text}**" if m[j] == "best" else f"<u>{text}</u>" if m[j] == "second" else text)
        unit = f" [{row.unit}]" if row.unit else ""
        label = f"{row.label}{unit} {_arrow(row, False, t.arrows)}".rstrip()
        out.append(f"| {label} | " + " | ".join(cells) + " |")
    out += [""] + [f"{t.caption}"] * bool(t.caption) + t.notes
    return "\n".join(out) + "\n"


def to_csv(t: Table) -> str:
    marks = t.marks()
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow([t.row_header.lower(), "unit", "higher_is_better"] + [f"{c}{s}" for c in t.columns for s in ("", " low", " high", " rank")])
    for row, m in zip(t.rows, marks):
        cells = []
        for j in range(len(t.columns)):
            lo, hi = row.intervals[j] if row.intervals else (math.nan, math.nan)
            cells += [row.values[j], lo, hi, m[j]]
        w.writerow([row.label, row.unit, row.higher_is_better] + cells)
    return buf.getvalue()


RENDERERS = {"latex": (to_latex, "tex"), "md": (to_markdown, "md"), "csv": (to_csv, "csv")}
