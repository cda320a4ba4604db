"""docs/design.md is the contract: its connector tables and its wiring match the built FMUs and SSDs."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from conftest import SSP_DIR, built_fmu
from fmpy import read_model_description

from orchestrator.core.ssp.read import read_system

ROOT = Path(__file__).resolve().parents[1]
DESIGN = (ROOT / "docs" / "design.md").read_text()
CORNERS = ("fl", "fr", "rl", "rr")
TICK = re.compile(r"`([^`]+)`")


def _section(text: str, heading: str) -> str:
    """The text under ``heading`` (a markdown heading line) up to the next heading of its level."""
    level = heading.split(" ", 1)[0]
    start = text.index(heading + "\n") + len(heading) + 1
    nxt = re.search(rf"^{level} ", text[start:], flags=re.M)
    return text[start : start + nxt.start()] if nxt else text[start:]


def _rows(text: str) -> list[list[str]]:
    """Body rows of every markdown table in ``text``, as lists of cells."""
    rows = []
    for line in text.splitlines():
        if line.startswith("|") and not re.match(r"\|[-| ]+\|$", line):
            cells = [c.strip() for c in line.strip("|").split("|")]
            if TICK.match(cells[0]):
                rows.append(cells)
    return rows


def _expand(name: str) -> list[str]:
    return [name.replace("<c>", c) for c in CORNERS] if "<c>" in name else [name]


def _documented(fmu_heading: str) -> dict[str, dict]:
    """name -> {causality, unit, deps} as design.md's connector tables state them."""
    sec = _section(_section(DESIGN, "## 3. Connectors"), f"### {fmu_heading}")
    out: dict[str, dict] = {}
    causality = None
    for block in re.split(r"\n(?=Inputs|Outputs)", sec):
        if block.startswith("Inputs"):
            causality = "input"
        elif block.startswith("Outputs"):
            causality = "output"
        for cells in _rows(block):
            name = TICK.match(cells[0]).group(1)
            if cells[1] in ("input", "output"):
                caus, unit, meaning = cells[1], cells[2], cells[3]
            else:
                caus, unit, meaning = causality, cells[1], cells[2]
            feed = re.search(r"feedthrough from (.*)$", meaning)
            for n in _expand(name):
                out[n] = {"causality": caus, "unit": unit, "feed": feed.group(1) if feed else None}
    return out


def _fmu_connectors(model: str):
    md = read_model_description(str(built_fmu(model)))
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    deps = {u.variable.name: {d.name for d in (u.dependencies or [])} for u in md.outputs}
    io = {v.name: v for v in md.modelVariables if v.causality in ("input", "output")}
    return io, inputs, deps


def _expected_deps(feed: str | None, inputs: list[str], name: str) -> set[str]:
    if feed is None:
        return set()
    if feed.startswith("every input"):
        return set(inputs)
    return {n for t in TICK.findall(feed) for n in _expand(t)}


@pytest.mark.parametrize(
    "heading, model",
    [
        ("VehicleRoad", "VehicleRoad"),
        ("PmsmUef", "PmsmUef"),
        ("DpccDrive", "DpccDrive"),
        ("DmpcController and PidController (the controller slot)", "PidController"),
        ("DmpcController and PidController (the controller slot)", "DmpcController"),
    ],
)
def test_connector_tables_match_the_fmu(heading, model):
    doc = _documented(heading)
    io, inputs, deps = _fmu_connectors(model)
    extra = set(io) - set(doc)
    if model == "DmpcController":  # diagnostics, named in the prose under the tables
        prose = _section(_section(DESIGN, "## 3. Connectors"), f"### {heading}")
        extra -= {n for n in TICK.findall(prose)}
    assert not extra, f"{model} connectors missing from design.md: {sorted(extra)}"
    assert not set(doc) - set(io), f"design.md names connectors {model} lacks: {sorted(set(doc) - set(io))}"
    for name, d in doc.items():
        v = io[name]
        assert v.causality == d["causality"], (name, v.causality, d["causality"])
        assert v.unit == d["unit"], (name, v.unit, d["unit"])
        if v.causality == "output":
            want = _expected_deps(d["feed"], inputs, name)
            assert deps.get(name, set(inputs)) == want, (name, deps.get(name), want)


def _names(cell: str, previous: str | None = None) -> list[str]:
    """``inst.var`` names of a wiring cell; a bare ``var`` takes the instance of the one before."""
    out = []
    for tok in TICK.findall(cell):
        if "." not in tok:
            tok = f"{(out[-1] if out else previous).split('.')[0]}.{tok}"
        out.append(tok)
    return out


def _documented_wiring(with_controller: bool) -> set[tuple[str, str]]:
    sec = _section(DESIGN, "## 4. Wiring")
    tables = sec.split("and, where there is a controller:")
    rows = _rows(tables[0]) + (_rows(tables[1].split("Every connection")[0]) if with_controller else [])
    links = set()
    for src_cell, dst_cell in rows:
        src = _names(src_cell)
        if "of the same names" in dst_cell:
            dst = [f"controller.{s.split('.', 1)[1]}" for s in src]
        else:
            dst = _names(dst_cell)
        assert len(src) == len(dst), (src_cell, dst_cell)
        for a, b in zip(src, dst, strict=True):
            for c in CORNERS:
                links.add((a.replace("<c>", c), b.replace("<c>", c)))
    return links


@pytest.mark.parametrize("variant", ["SystemStructure", "Pid", "Passive"])
def test_wiring_matches_every_variant(variant):
    system = read_system(SSP_DIR / "IwmEv.ssp", variant)
    try:
        actual = {
            (f"{c.start_element}.{c.start_connector}", f"{c.end_element}.{c.end_connector}")
            for c in system.connections
        }
        assert all(c.factor == 1.0 and c.offset == 0.0 for c in system.connections)
        names = {c.name for c in system.components}
    finally:
        system.archive.close()
    assert ("controller" in names) == (variant != "Passive")
    assert actual == _documented_wiring(variant != "Passive")
    expected_sources = {"SystemStructure": "DmpcController", "Pid": "PidController"}
    if variant in expected_sources:
        src = system.component("controller").source
        assert src.endswith(f"{expected_sources[variant]}.fmu"), src
