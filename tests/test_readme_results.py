"""The README's results, as it states them: Tables 1 and 2 (seed 1) re-run and every figure of the
README's table held to its printed precision, the sentence on DMPC against PID and the paper,
and the sentence on road seeds 1-10 held to what ``benchmarks.study_table_seeds`` checks."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from benchmarks.study_controllers import PAPER, TARGETS
from benchmarks.study_table_seeds import BVA_0_5, BVA_MARGIN, PITCH_20, README_CLAIM, cells, seed_tables
from orchestrator.study.paper.tables import DISPLAY

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
TEXT = " ".join(README.split())  # the README's prose with its line breaks undone
SCENARIO = {"20 m/s": "const_20", "0–5 m/s": "accel_0_5"}
KEYS = {
    "body acceleration RMS": ["bva_rms"],
    "suspension deflection": ["sd_rms"],
    "roll / pitch": ["roll_rms", "pitch_rms"],
    "relative eccentricity": ["re_rms"],
}


def _numbers(cell: str) -> list[str]:
    """The figures of a cell as printed (signs as ASCII), in order."""
    return re.findall(r"[+−-]?\d+\.\d+", cell.replace("**", ""))


def _value(text: str) -> float:
    return float(text.replace("−", "-"))


def _half_unit(text: str) -> float:
    """Half a unit in the last printed digit: the rounding a printed figure allows."""
    return 0.5 * 10.0 ** -len(text.split(".")[1])


def readme_table() -> list[tuple[str, str, list[str], list[str], list[str], list[str]]]:
    """Rows of the README's Tables 1-2: (scenario, metric keys, passive, PID, DMPC, paper)."""
    start = README.index("| | passive | PID | DMPC | paper: PID / DMPC |")
    rows = []
    for line in README[start:].splitlines()[2:]:
        if not line.startswith("|"):
            break
        label, passive, pid, dmpc, paper = (c.strip() for c in line.strip("|").split("|"))
        where, what = label.split(": ", 1)
        rows.append((SCENARIO[where], KEYS[what], *map(_numbers, (passive, pid, dmpc, paper))))
    return rows


def test_the_readme_table_has_every_figure_of_the_two_tables():
    rows = readme_table()
    assert sorted((s, k) for s, keys, *_ in rows for k in keys) == sorted(
        (s, k) for s in SCENARIO.values() for k in ("bva_rms", "sd_rms", "roll_rms", "pitch_rms", "re_rms")
    )
    for scenario, keys, passive, pid, dmpc, paper in rows:
        assert len(passive) == len(pid) == len(dmpc) == len(keys) and len(paper) == 2 * len(keys)
        for i, key in enumerate(keys):  # the paper's columns: its PID and DMPC reductions
            p0, p1, p2 = PAPER[scenario][key]
            for text, ref in ((paper[2 * i], p1), (paper[2 * i + 1], p2)):
                assert _value(text) == pytest.approx(100 * (ref - p0) / p0, abs=_half_unit(text)), (key, text)


@pytest.fixture(scope="module")
def seed_1():
    """Tables 1 and 2 of the default road (seed 1), by scenario: six whole runs, one worker."""
    return seed_tables(None, (1,), workers=1)[1]


@pytest.mark.slow
def test_the_readme_tables_are_the_runs(seed_1):
    """Every figure of the README's table, re-run: passive in the table's unit and the PID and
    DMPC changes against passive (%), each within the rounding of its printed digits."""
    by_key = {(s, r["key"]): r for s, t in seed_1.items() for r in t}
    for scenario, keys, passive, pid, dmpc, _ in readme_table():
        for i, key in enumerate(keys):
            row = by_key[scenario, key]
            assert row["passive"] == pytest.approx(_value(passive[i]), abs=_half_unit(passive[i])), (key, row)
            for text, name in ((pid[i], "PID"), (dmpc[i], "DMPC")):
                change = -row[f"{name}_decrease_pct"]
                assert change == pytest.approx(_value(text), abs=_half_unit(text)), (
                    scenario,
                    key,
                    name,
                    change,
                )


@pytest.mark.slow
def test_the_readme_sentences_on_dmpc_against_pid_and_the_paper_are_the_runs(seed_1):
    text = TEXT
    c = cells(seed_1)
    assert c["missed"] == README_CLAIM[1] == []  # beats PID on every metric, never worse than passive
    d, p = c["decrease"][BVA_0_5]
    margin = re.search(r"0–5 m/s body acceleration by (\d+\.\d+) points\)", text).group(1)
    assert d - p == pytest.approx(float(margin), abs=_half_unit(margin))
    # the 12 targets of the tuning: the paper's DMPC reductions, the tyre load no more than 10 % worse
    short = {(s, k): goal - c["decrease"][s, k][0] for s, g in TARGETS.items() for k, goal in g.items()}
    n = sum(x <= 0 for x in short.values())
    assert f"DMPC reaches {n} of the paper's {len(short)} reductions" in text
    short = {key: x for key, x in short.items() if x > 0}
    for (scenario, key), stated in (
        (
            ("const_20", "sd_rms"),
            re.search(r"suspension deflection misses by (\d+\.\d) points", text).group(1),
        ),
        (("const_20", "re_rms"), re.search(r"eccentricity by (\d+\.\d)", text).group(1)),
    ):
        assert short[scenario, key] == pytest.approx(float(stated), abs=_half_unit(stated)), (key, short)
    assert "(body acceleration and eccentricity miss by about 10 points each)" in text
    about = [short["accel_0_5", "bva_rms"], short["accel_0_5", "re_rms"]]
    assert all(9.5 <= x < 10.5 for x in about), about  # "about 10": 10 to the nearest point
    assert sorted(short) == [
        ("accel_0_5", "bva_rms"),
        ("accel_0_5", "re_rms"),
        ("const_20", "re_rms"),
        ("const_20", "sd_rms"),
    ]
    assert DISPLAY["sd_rms"][1] == "cm" and DISPLAY["re_rms"][1] == "mm"  # the table's units


def test_the_readme_sentence_on_road_seeds_is_the_studys_claim():
    """``python -m benchmarks.study_table_seeds`` fails when its runs leave README_CLAIM; this holds
    the README's sentence to README_CLAIM."""
    text = TEXT

    def listed(seeds):
        seeds = [str(s) for s in seeds]
        return ", ".join(seeds[:-1]) + " and " + seeds[-1] if len(seeds) > 1 else seeds[0]

    every = [s for s, missed in README_CLAIM.items() if not missed]
    bva = [s for s, missed in README_CLAIM.items() if missed == [BVA_0_5]]
    pitch = [s for s, missed in README_CLAIM.items() if missed == [PITCH_20]]
    assert sorted(every + bva + pitch) == sorted(README_CLAIM)  # no seed misses anything else
    assert f"road seeds {min(README_CLAIM)}–{max(README_CLAIM)}" in text
    assert f"beats PID on all 12 cells on seeds {listed(every)};" in text
    assert (
        f"on seeds {listed(bva)} the PID has the better 0–5 m/s body acceleration "
        f"(by less than {BVA_MARGIN:g} points)" in text
    )
    assert f"on seed {listed(pitch)} the better 20 m/s pitch" in text
    assert "DMPC is never worse than passive on any seed" in text


@pytest.fixture(scope="module")
def passive_emc():
    """Passive with and without the EMC in every scenario of the study (26 whole runs, two worker
    processes), as the paper study keys them."""
    from concurrent.futures import ProcessPoolExecutor

    from orchestrator.study.paper import findings as F
    from orchestrator.study.paper.jobs import Job, _run_job

    jobs = [
        Job("Passive", n, emc) for n in (*F.CONST, *F.ACCEL, *F.DECEL, "fishhook_20") for emc in (True, False)
    ]
    with ProcessPoolExecutor(max_workers=2) as pool:
        done = list(pool.map(_run_job, [None] * len(jobs), jobs))
    assert all(r["status"] == "ok" for r in done), [
        (j.key, r["error"]) for j, r in zip(jobs, done, strict=True) if r["error"]
    ]
    return {j.key: r for j, r in zip(jobs, done, strict=True)}


def _figure(pattern: str) -> str:
    found = re.search(pattern, TEXT)
    assert found, pattern
    return found.group(1)


@pytest.mark.slow
def test_the_readme_emc_findings_are_the_runs(passive_emc):
    """The findings paragraph and the EMC sentence of the README (passive, seed 1): each figure
    within the rounding of its printed digits, each verdict as the study's findings give it."""
    from orchestrator.study.paper import findings as F

    change = {n: F._change(passive_emc, n) for n in (*F.CONST, *F.ACCEL, *F.DECEL, "fishhook_20")}

    def ratio(n, key):
        return 1 + change[n][0][key] / 100

    def near(value, text):
        assert value == pytest.approx(_value(text), abs=_half_unit(text) if "." in text else 0.5), (
            value,
            text,
        )

    # "multiplies the eccentricity and the UEF by 2.4-2.5 at every constant speed"
    lo, hi = _figure(r"UEF by (\d\.\d–\d\.\d) at every constant speed").split("–")
    ratios = [ratio(n, k) for n in F.CONST for k in ("re_rms", "uef_rms")]
    near(min(ratios), lo)
    near(max(ratios), hi)
    others = [
        abs(change[n][0][k])
        for n in F.CONST
        for k in ("bva_rms", "sd_rms", "tdl_rms", "roll_rms", "pitch_rms")
    ]
    near(max(others), _figure(r"other metrics move by at most (\d\.\d) %"))
    tdl = _figure(r"the tyre load (\d) % lower with it")
    for n in F.CONST:
        near(-change[n][0]["tdl_rms"], tdl)
    # 0-5 m/s and 5-0 m/s: "RE ×3.8 and ×4.0, body acceleration +16 % and +12 %", the peak time
    re_a, re_d = _figure(r"\(RE ×(\d\.\d and ×\d\.\d), body").split(" and ×")
    near(ratio("accel_0_5", "re_rms"), re_a)
    near(ratio("decel_5_0", "re_rms"), re_d)
    bva_a, bva_d = _figure(r"body acceleration \+(\d+ % and \+\d+) %, below").split(" % and +")
    near(change["accel_0_5"][0]["bva_rms"], bva_a)
    near(change["decel_5_0"][0]["bva_rms"], bva_d)
    for group, worst in ((F.ACCEL, "accel_0_5"), (F.DECEL, "decel_5_0")):  # "the EMC's effect is largest"
        for key in ("re_rms", "bva_rms"):
            assert max(group, key=lambda n: change[n][0][key]) == worst, (group, key)
    near(
        F._peak_time(passive_emc["accel_0_5_Passive_emc_on"]), _figure(r"the resonance peaks at (\d\.\d\d) s")
    )
    # fishhook: "the lateral metrics move by less than 0.5 % but body acceleration does not rise"
    lateral = [abs(change["fishhook_20"][0][k]) for k in ("yaw_rate_rms", "sideslip_rms", "rcf_rms")]
    assert max(lateral) < float(_figure(r"the lateral metrics move by less than (\d\.\d) %")), lateral
    assert change["fishhook_20"][0]["bva_rms"] <= 0
    # "multiplies the eccentricity by 2.5 at 20 m/s (0.071 → 0.179 mm) and by 3.8 in the 0–5 m/s"
    near(ratio("const_20", "re_rms"), _figure(r"multiplies the eccentricity by (\d\.\d) at 20 m/s"))
    off, on = _figure(r"at 20 m/s \((\d\.\d+ → \d\.\d+) mm\)").split(" → ")
    near(1e3 * change["const_20"][2]["re_rms"], off)
    near(1e3 * change["const_20"][1]["re_rms"], on)
    near(ratio("accel_0_5", "re_rms"), _figure(r"at 20 m/s \(\S+ → \S+ mm\) and by (\d\.\d) in the 0–5"))
    near(
        change["const_20"][0]["bva_rms"],
        _figure(r"at 20 m/s \((−\d\.\d) % body acceleration\)"),
    )
    # the verdicts the paragraph gives, in its order (one for the acceleration and deceleration)
    got = [r["verdict"] for r in F.findings(passive_emc, [], [])][:6]
    stated = re.findall(
        r"\((holds|partly|does not hold)\)", _figure(r"The findings, with the defaults (.*?) DMPC beats")
    )
    assert stated == [*got[:3], got[3], got[5]] and got[3] == got[4], (stated, got)


def test_the_seed_study_flags_a_seed_that_leaves_the_readme_claim():
    """``stale`` on made-up tables: seed 1 as claimed, then a missed cell, a wider PID lead on the
    0-5 m/s body acceleration, and a cell worse than passive each flag it."""
    from benchmarks.study_table_seeds import stale

    keys = ("bva_rms", "sd_rms", "tdl_rms", "roll_rms", "pitch_rms", "re_rms")

    def tables(**changed):
        """Every cell DMPC 5 % / PID 1 % below passive, but the ``scenario.metric=(dmpc, pid)`` given."""

        def row(s, k):
            d, p = changed.get(f"{s}.{k}", (5.0, 1.0))
            return {"key": k, "DMPC_decrease_pct": d, "PID_decrease_pct": p}

        return {s: [row(s, k) for k in keys] for s in ("accel_0_5", "const_20")}

    assert stale({1: tables()}) == {}
    assert stale({3: tables(**{"accel_0_5.bva_rms": (2.0, 2.1)})}) == {}  # claimed: PID ahead, by < 0.4
    assert set(stale({1: tables(**{"const_20.sd_rms": (1.0, 2.0)})})) == {1}
    assert set(stale({3: tables(**{"accel_0_5.bva_rms": (2.0, 2.5)})})) == {3}
    assert set(stale({3: tables(**{"accel_0_5.bva_rms": (-1.0, -0.9)})})) == {3}
