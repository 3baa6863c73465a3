"""The timing harness of every script in ``benchmarks/``: time a callable, print one markdown table.

Each script times its fast path and a naive reference in the same run and prints a table whose ratio
column compares every row with the baseline rows it names, under a line naming the machine (CPU model,
torch's CPU capability and bf16 flags, torch version, threads): ratios measured in one run compare,
absolute times differ between machines. The pieces several scripts share (the synthetic training
batches, bf16 autocast, the value-and-gradient agreement check) live here too.
"""

from __future__ import annotations

import contextlib
import math
import os
import statistics
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from semsight_bench.benchmark.config import load_raw
from semsight_bench.precision import detect_machine


# ----------------------------------------------------------------------------- timing
@dataclass(frozen=True)
class Timing:
    """Seconds per unit of each timed call or round (wall clock and process CPU, all threads).

    The median is the figure a table shows, ``spread`` (half the range) how much the rounds disagreed
    and ``best`` the fastest round (other processes on a shared machine only slow a round down);
    ``units`` is what each round handled and ``result`` what the last call returned.
    """

    wall: tuple[float, ...]
    cpu: tuple[float, ...] = ()
    units: tuple[float, ...] = ()
    result: Any = None

    @property
    def median(self) -> float:
        return statistics.median(self.wall)

    @property
    def spread(self) -> float:
        return (max(self.wall) - min(self.wall)) / 2

    @property
    def best(self) -> float:
        return min(self.wall)

    @property
    def cpu_median(self) -> float:
        return statistics.median(self.cpu)

    @property
    def cpu_best(self) -> float:
        return min(self.cpu)


def time_items(fn: Callable[[Any], Any], items: Iterable[Any], *, warmup: int = 0,
               units: Callable[[Any], float] | None = None) -> Timing:
    """Time ``fn(item)`` once per item with ``time.perf_counter`` (and ``time.process_time``).

    ``warmup`` untimed calls on the first item go first (compilation, caches); ``units(result)``, when
    given, is how many units (steps, samples) a call handled, and its times are then per unit.
    """
    items = list(items)
    for _ in range(warmup if items else 0):
        fn(items[0])
    wall, cpu, counts, result = [], [], [], None
    for item in items:
        t0, c0 = time.perf_counter(), time.process_time()
        result = fn(item)
        c1, t1 = time.process_time(), time.perf_counter()
        n = max(float(units(result)), 1e-12) if units is not None else 1.0
        wall.append((t1 - t0) / n)
        cpu.append((c1 - c0) / n)
        counts.append(n)
    return Timing(tuple(wall), tuple(cpu), tuple(counts), result)


def time_call(fn: Callable[[], Any], *, repeats: int = 5, warmup: int = 1, number: int = 1,
              units: Callable[[Any], float] | None = None) -> Timing:
    """Time ``fn()``: ``warmup`` untimed calls, then ``repeats`` rounds of ``number`` calls each.

    Times are per call (divided by ``number``) and, with ``units``, per unit of the round's last result.
    """
    for _ in range(warmup):
        fn()

    def round_(_: int) -> Any:
        out = None
        for _ in range(number):
            out = fn()
        return out

    count = units if units is not None else (lambda _: 1.0)
    return time_items(round_, range(max(1, repeats)), units=lambda out: number * count(out))


def set_threads(threads: int | None) -> None:
    """Set torch's intra-op threads (0 or None: keep torch's default)."""
    if threads:
        torch.set_num_threads(threads)


# ----------------------------------------------------------------------------- the machine
def machine_line() -> str:
    """One line naming the machine: CPU model, torch capability, bf16 flags, GPU, torch version, threads."""
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return (f"machine: {detect_machine().describe()}; torch {torch.__version__}, "
            f"{torch.get_num_threads()} torch threads, {usable} of {os.cpu_count()} CPUs usable")


def header(what: str) -> str:
    """What a script measures, then the machine line (print it once threads and pinning are set)."""
    return f"{what}\n{machine_line()}"


# ----------------------------------------------------------------------------- tables
def fmt(value: float, digits: int = 4) -> str:
    """A figure with ``digits`` significant digits (all those of its integer part), never in exponent form."""
    if not math.isfinite(value) or value == 0:
        return "0" if value == 0 else str(value)
    if abs(value) >= 10 ** (digits - 1):
        return f"{value:,.0f}"
    return f"{value:.{min(7, digits - 1 - math.floor(math.log10(abs(value))))}f}"


def fmt_ratio(ratio: float) -> str:
    """A ratio as ``2.19x``, ``36.4x`` or ``2,699x``."""
    return f"{ratio:.2f}x" if ratio < 10 else f"{ratio:.1f}x" if ratio < 100 else f"{ratio:,.0f}x"


def markdown(head: Sequence[str], rows: Iterable[Sequence[str]], right: Sequence[bool] = ()) -> str:
    """A markdown table, columns padded so that it also reads as plain text; ``right[i]``: right-align."""
    rows = [[str(c) for c in r] for r in rows]
    widths = [max([len(str(h))] + [len(r[i]) for r in rows]) for i, h in enumerate(head)]
    align = [bool(right[i]) if i < len(right) else False for i in range(len(head))]

    def line(cells: Sequence[str]) -> str:
        return "| " + " | ".join(c.rjust(w) if a else c.ljust(w)
                                 for c, w, a in zip(cells, widths, align, strict=True)) + " |"

    rule = "|".join("-" * (w + 1) + ":" if a else "-" * (w + 2) for w, a in zip(widths, align, strict=True))
    return "\n".join([line([str(h) for h in head]), f"|{rule}|", *(line(r) for r in rows)])


@dataclass(frozen=True)
class Row:
    """One measured line: ``value`` in ``unit``, compared with the rows named in ``baselines`` (if any)."""

    name: str
    value: float
    unit: str = "ms"
    spread: float | None = None
    baselines: tuple[str, ...] = ()
    higher_is_better: bool = False
    cells: tuple[str, ...] = ()


class Table:
    """Rows printed as a markdown table with a ratio column against baselines measured in the same run.

    A ratio says how many times better a row is than a baseline (baseline time / row time, or row
    rate / baseline rate): above 1 the row wins. A row may name several baselines (one ratio each), a
    baseline row shows 1.00x and a row compared with nothing leaves the column blank. One baseline for
    the whole table is named in the ratio's header, several get a column of their own; several units
    get a unit column.
    """

    def __init__(self, first: str = "measure", columns: Sequence[str] = (), ratio: str = "speed-up") -> None:
        self.first, self.columns, self.ratio_title = first, tuple(columns), ratio
        self.rows: list[Row] = []

    def add(self, name: str, value: float, unit: str = "ms", *, spread: float | None = None,
            baseline: str | Sequence[str] | None = None, higher_is_better: bool = False,
            cells: Sequence[Any] = ()) -> Row:
        """Append a row of an already computed figure, compared with the row(s) named ``baseline``."""
        if len(cells) != len(self.columns):
            raise ValueError(f"{name}: {len(cells)} cells for columns {self.columns}")
        bases = (baseline,) if isinstance(baseline, str) else tuple(baseline or ())
        row = Row(name, float(value), unit, spread, bases, higher_is_better, tuple(str(c) for c in cells))
        self.rows.append(row)
        return row

    def add_timing(self, name: str, timing: Timing, *, rate: str | None = None, units: float = 1.0,
                   best: bool = False, baseline: str | Sequence[str] | None = None,
                   cells: Sequence[Any] = ()) -> Row:
        """Append a timed row: ms per unit (``units`` per timed call), or with ``rate`` (its unit, e.g.
        ``samples/s``) units per second; the median of the rounds, or with ``best`` the fastest one."""
        if rate is not None:
            values = [units / w for w in timing.wall]
            value = max(values) if best else statistics.median(values)
        else:
            values = [1e3 * w / units for w in timing.wall]
            value = min(values) if best else statistics.median(values)
        spread = (max(values) - min(values)) / 2 if len(values) > 1 else None
        return self.add(name, value, rate or "ms", spread=spread, baseline=baseline,
                        higher_is_better=rate is not None, cells=cells)

    def row(self, name: str) -> Row:
        """The row called ``name``."""
        for r in self.rows:
            if r.name == name:
                return r
        raise KeyError(f"no row {name!r} in the table (rows: {[r.name for r in self.rows]})")

    def ratios(self, row: Row | str) -> list[float]:
        """How many times better ``row`` is than each baseline ([1.0] for a baseline, [] if not compared)."""
        row = self.row(row) if isinstance(row, str) else row
        if not row.baselines:
            return [1.0] if any(row.name in r.baselines for r in self.rows) else []
        out = []
        for base in (self.row(b) for b in row.baselines):
            if row.value == 0 or base.value == 0:
                out.append(math.inf)
            else:
                out.append(row.value / base.value if row.higher_is_better else base.value / row.value)
        return out

    def ratio(self, row: Row | str) -> float | None:
        """``row``'s ratio against its first baseline (1.0 for a baseline, None if not compared)."""
        found = self.ratios(row)
        return found[0] if found else None

    def render(self) -> str:
        """The table as markdown."""
        bases = list(dict.fromkeys(b for r in self.rows for b in r.baselines))
        units = list(dict.fromkeys(r.unit for r in self.rows))
        spread = any(r.spread is not None for r in self.rows)
        several = len(bases) > 1
        head = [self.first, *self.columns, units[0] if len(units) == 1 else "value"]
        head += ["unit"] * (len(units) > 1) + ["±"] * spread + ["baseline"] * several
        head.append(f"{self.ratio_title} vs {bases[0]}" if len(bases) == 1 else self.ratio_title)
        lines = []
        for r in self.rows:
            cells = [r.name, *r.cells, fmt(r.value)] + [r.unit] * (len(units) > 1)
            cells += [fmt(r.spread, 2) if r.spread is not None else ""] * spread
            cells += ["; ".join(r.baselines)] * several
            lines.append(cells + ["; ".join(fmt_ratio(x) for x in self.ratios(r))])
        right = [False] + [True] * len(self.columns) + [True] + [False] * (len(units) > 1) + [True] * spread
        return markdown(head, lines, right + [False] * several + [True])

    def print(self) -> None:
        print(self.render(), flush=True)

    def to_dict(self) -> list[dict[str, Any]]:
        """The rows as JSON-ready dicts (ratios included)."""
        return [{"name": r.name, "value": r.value, "unit": r.unit, "spread": r.spread,
                 "baselines": list(r.baselines), "ratios": self.ratios(r),
                 **dict(zip(self.columns, r.cells, strict=True))} for r in self.rows]


# ----------------------------------------------------------------------------- torch helpers
def autocast(bf16: bool, device: str = "cpu") -> contextlib.AbstractContextManager:
    """bfloat16 autocast on ``device`` (what ``precision: bf16-mixed`` does), or nothing."""
    return torch.autocast(device, dtype=torch.bfloat16) if bf16 else contextlib.nullcontext()


def value_and_grad(fn: Callable[[torch.Tensor], torch.Tensor], x: torch.Tensor,
                   grad_out: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """``fn(x)`` and its gradient with respect to ``x`` (for ``grad_out`` when the output is not a scalar)."""
    leaf = x.detach().clone().requires_grad_()
    out = fn(leaf)
    (grad,) = torch.autograd.grad(out, leaf, grad_out)
    return out.detach(), grad


def check_agreement(what: str, fast: Callable[[torch.Tensor], torch.Tensor],
                    reference: Callable[[torch.Tensor], torch.Tensor], x: torch.Tensor, *,
                    tol: tuple[float, float] = (1e-5, 1e-6),
                    grad_tol: tuple[float, float] | None = (1e-4, 1e-9),
                    grad_out: torch.Tensor | None = None) -> None:
    """Exit unless ``fast`` and ``reference`` agree on ``x`` (value within ``tol`` = (rtol, atol), gradient
    within ``grad_tol``; None: value only): a faster kernel that computes something else is no result."""
    if grad_tol is None:
        with torch.no_grad():
            a, b = fast(x), reference(x)
        ok = torch.allclose(a, b, *tol)
    else:
        (a, ga), (b, gb) = value_and_grad(fast, x, grad_out), value_and_grad(reference, x, grad_out)
        ok = torch.allclose(a, b, *tol) and torch.allclose(ga, gb, *grad_tol)
    if not ok:
        worst = (a.double() - b.double()).abs().max().item()
        raise SystemExit(f"{what}: the fast form disagrees (largest difference {worst:.3g})")


# ----------------------------------------------------------------------------- shared data
QUICK_CONFIG = Path(__file__).resolve().parent.parent / "configs" / "benchmark" / "quick.yaml"


def quick_recipe() -> dict[str, Any]:
    """The ``init_args`` of quick.yaml's first model, the PSPNet the main job trains (read from the file by
    the benchmark's own loader, so a timing follows the shipped recipe)."""
    return dict(load_raw(QUICK_CONFIG)["models"][0]["init_args"])


def recipe_text(recipe: dict[str, Any]) -> str:
    """``key=value`` pairs of a recipe, for a table's header."""
    return ", ".join(f"{k}={v}" for k, v in recipe.items())


def synthetic_batches(n: int, batch: int, size: int, seed: int = 0) -> list[dict[str, torch.Tensor]]:
    """``n`` training batches in the datamodule's batch contract: blocky label maps (8 px blocks), a
    left part explored, the 14-channel input of that state, a query room class and its target mask."""
    g = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        coarse = g.integers(0, 10, size=(batch, size // 8, size // 8))
        labels = np.kron(coarse, np.ones((8, 8), dtype=np.int64))
        limit = g.integers(size // 4, 3 * size // 4, size=(batch, 1, 1))
        explored = np.broadcast_to(np.arange(size)[None, None, :] < limit, labels.shape).copy()
        x = np.zeros((batch, 14, size, size), np.float32)
        x[:, 3] = explored
        x[:, 4:] = (labels[:, None] == np.arange(10)[None, :, None, None]) & explored[:, None]
        x[:, 2] = explored & (labels == 7)
        query = g.integers(0, 6, size=batch)
        out.append({"x": torch.from_numpy(x), "labels": torch.from_numpy(labels),
                    "explored": torch.from_numpy(explored), "query": torch.from_numpy(query),
                    "target": torch.from_numpy((labels == query[:, None, None]).astype(np.float32))})
    return out
