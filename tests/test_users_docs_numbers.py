"""The numbers README and docs/findings.md quote are those of the kept summaries, and README is a user's page.

The demo's printed result in README is generated from
``analysis/demo_run/summary.json`` by the code that prints it
(:func:`vane_dem.cli.study.brief_text`), so it must match to the character;
the letter study's quoted numbers are read back from
``analysis/letter/summary.json``, each to the digits the page quotes.  A
rerun of a kept study that moves a number fails here until the page says
the new one.
"""

import json
import re
from pathlib import Path

import pytest

import vane_dem
from vane_dem.cli.study import brief_text
from vane_dem.study.products.figure_index import REPLICA_FIGURES
from vane_dem.study.products.over_replicas import replicated_report

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
FINDINGS = (ROOT / "docs" / "findings.md").read_text()
#: the two commands README starts with, unchanged (a fresh clone's first and second thing to type)
FIRST = ["# vane_dem", "", "```bash",
         "python3 -m venv .venv && . .venv/bin/activate && pip install -q -e . && vane-dem demo --out demo_out",
         'python3 -m venv .venv && . .venv/bin/activate && pip install -q -e ".[test]" && python -m pytest -q',
         "```"]


def _summary(name: str) -> dict:
    return json.loads((ROOT / "analysis" / name / "summary.json").read_text())


def g(x: float, digits: int = 3) -> str:
    """``x`` to ``digits`` significant figures, as the pages write it."""
    return f"{x:.{digits}g}"


def iv(d: dict, unit: str = "", digits: int = 3) -> str:
    """``23.2 Pa [18.9, 30.6]``: a summary interval as the pages quote it."""
    lo, hi = d["ci"]
    return f"{g(d['value'], digits)}{' ' + unit if unit else ''} [{g(lo, digits)}, {g(hi, digits)}]"


def claim(c: dict, digits: int = 3) -> str:
    lo, hi = c["ci"]
    return f"{g(c['estimate'], digits)} [{g(lo, digits)}, {g(hi, digits)}]"


def flat(text: str) -> str:
    """The page with its line breaks as spaces: a quote may wrap."""
    return " ".join(text.split())


def test_readme_starts_with_the_two_commands_and_stays_short():
    lines = README.splitlines()
    assert lines[:6] == FIRST
    assert len(lines) <= 200, f"README has {len(lines)} lines; move detail to docs/"


def test_readme_shows_the_demo_result_as_the_demo_prints_it():
    printed = "\n".join(brief_text(vane_dem.read_study(ROOT / "analysis" / "demo_run"), "demo_out"))
    blocks = re.findall(r"```text\n(.*?)\n```", README, flags=re.S)
    assert printed in blocks, "README's demo output is not what the kept demo summary prints (regenerate it)"
    assert len(printed.splitlines()) <= 30


def test_readme_quotes_the_letter_study_as_its_summary_has_it():
    s, text = _summary("letter"), flat(README)
    ratios = [r["sigma_D_measured"] / r["sigma_Y"] for r in s["replica_list"]]
    drift = [p["elastic_drift"] for p in s["points"]]
    letter = [p["elastic_drift_letter"] for p in s["points"]]
    v = s["verdict"]["eta_ratio"]
    for quote in (f"sigma_D measured (no fit) = {iv(s['sigma_D_measured'], 'Pa')}",
                  f"against sigma_Y = {iv(s['sigma_Y'], 'Pa')}",
                  f"({g(min(ratios))}-{g(max(ratios))} sigma_Y per replica)",
                  f"fit-free eta_DEM / eta_pred = {claim(v)}: `{v['status']}`",
                  f"`elastic_drift` = {g(min(drift), 2)}-{g(max(drift), 2)} per cycle against the letter's "
                  f"{g(min(letter), 2)}-{g(max(letter), 2)} at the same {len(s['points'])} points"):
        assert quote in text, quote
    # the wall time quoted is one whole run of the study from a fresh cache, as its timing log has it (the kept
    # summary's own timing may be a later invocation's that reused every record)
    took = int(re.search(r"the `letter` study took (\d+) min here from a fresh cache", text).group(1))
    log = json.loads((ROOT / "analysis" / "letter" / "timing.json").read_text())
    assert took in {round(e["wall_s"] / 60) for e in log if "fresh packing cache" in e.get("what", "")}


def test_findings_quote_the_letter_study_as_its_summary_has_it():
    s, text = _summary("letter"), flat(FINDINGS)
    v = s["verdict"]
    ratios = [r["sigma_D_measured"] / r["sigma_Y"] for r in s["replica_list"]]
    states = {k: sum(p["states"][k] for p in s["points"]) for k in ("drifting", "arrested", "undecided")}
    runs = sum(p["n_replicas"] for p in s["points"])
    e = v["eta_ratio"]
    fraction = f"{g(1 / e['estimate'], 2)} [{g(1 / e['ci'][1], 2)}, {g(1 / e['ci'][0], 2)}]"  # drift / the letter's
    for quote in (f"sigma_D measured on each packing = {iv(s['sigma_D_measured'], 'Pa')}",
                  f"{g(min(ratios), 2)}-{g(max(ratios), 2)} times its own sigma_Y",
                  f"sigma_Y = {iv(s['sigma_Y'], 'Pa')}",
                  f"eta_DEM / eta_pred = {claim(e)} (`{e['status']}`)",
                  f"the elastic drift is {fraction} of the letter's",
                  f"(`sigma0_dependence` {claim(v['sigma0_dependence'], 2)}, `{v['sigma0_dependence']['status']}`)",
                  f"no threshold (`{v['no_threshold']['status']}`, {g(v['no_threshold']['estimate'], 2)} of the",
                  f"p = {claim(v['omega_exponent'])} and q = {claim(v['delta_exponent'])} `unresolved`",
                  f"{states['drifting']} of {runs} runs drift, {states['arrested']} arrest, "
                  f"{states['undecided']} stay undecided",
                  f"then {claim(v['eta_ratio_fit'])} (`{v['eta_ratio_fit']['status']}`)",
                  f"and {iv(s['fit_fixed_G']['sigma_D'], 'Pa')}, and eta_ratio_fit"):  # the fit's, the last run
        assert quote in text, quote


def test_readme_and_findings_quote_the_threshold_study_as_its_summary_has_it():
    s = _summary("threshold")
    v = s["verdict"]
    drift = [p["elastic_drift"] for p in s["points"]]
    for page in (flat(README), flat(FINDINGS)):
        for quote in (f"{iv(s['sigma_D_arrest'], 'Pa')}", iv(s["threshold_hysteresis"]),
                      f"`sigma0_dependence` = {claim(v['sigma0_dependence'], 2)}", f"{claim(v['eta_ratio'])}",
                      f"`drift_settled` = {claim(v['drift_settled'], 2)}"):
            assert quote in page, quote
    assert v["sigma0_dependence"]["status"] == "disagrees" and v["drift_settled"]["status"] == "agrees"
    # the elastic drift range the findings quote, at every level and amplitude
    assert f"the elastic drift stays at {g(min(drift), 1)}-{g(max(drift), 2)}" in flat(FINDINGS)
    assert iv(s["sigma_D_measured"], "Pa").replace(" Pa", "") in flat(FINDINGS).replace(" Pa", "")
    # the wall time quoted: the whole study's invocations from a fresh cache, as its timing log has them
    log = json.loads((ROOT / "analysis" / "threshold" / "timing.json").read_text())
    assert f"{round((log[0]['wall_s'] + log[1]['wall_s']) / 60)} min" in flat(FINDINGS)


def test_readme_findings_and_the_study_quote_the_contact_account_as_its_summary_has_it():
    s = json.loads((ROOT / "analysis" / "contact_account" / "results.json").read_text())
    c, ctl = s["contact_account"], s["controls"]

    def ratio(variant: str, level: str, digits: int = 3) -> str:
        m = ctl[variant][level]["mean"]
        return f"{g(m['estimate'], digits)} [{g(m['lo'], digits)}, {g(m['hi'], digits)}]"

    kept = flat((ROOT / "analysis" / "contact_account" / "README.md").read_text())
    for page in (flat(README), flat(FINDINGS), kept):
        assert f"{claim(c)}, `unresolved`" in page and c["status"] == "unresolved"
    for page in (flat(FINDINGS), kept):
        for quote in (ratio("no_sliding", "s0.3"), ratio("no_sliding", "s0.8"), ratio("mindlin_force", "s0.3", 2),
                      ratio("mindlin_force", "s0.8")):
            assert quote in page, quote
        small = s["contact_drift"]["s0.8_d0.06"]["measured_over_predicted"]
        assert f"{g(small['estimate'])} [{g(small['lo'])}, {g(small['hi'])}]" in page
    assert f"{g(ctl['mindlin_force']['s0.3']['mean']['estimate'], 2)} at s = 0.3" in flat(README)


@pytest.mark.parametrize("page", ["faults.md", "contact-law.md", "verdict.md", "cost.md"])
def test_what_left_the_readme_is_linked_from_it(page):
    assert (ROOT / "docs" / page).is_file()
    assert f"](docs/{page})" in README


def test_the_fault_table_lives_in_docs_faults():
    text = (ROOT / "docs" / "faults.md").read_text()
    rows = [ln for ln in text.splitlines() if ln.startswith("| ") and "test_" in ln]
    assert len(rows) >= 12 and all(re.search(r"`test_\w+\.py`: \d+", r) for r in rows)
    assert "| fault | what vane_dem does | cases |" not in README


@pytest.mark.parametrize("name", ["letter", "demo_run", "letter_R0_3d", "sigma_D_demo", "threshold"])
def test_a_kept_study_report_is_what_its_summary_renders(name):
    """The top report.md is rendered from the result tree alone: read back from the kept summary.json, the report
    code gives the kept report to the character (its figures, kept beside it, named as the report links them)."""
    folder = ROOT / "analysis" / name
    kept = (folder / "report.md").read_text()
    figures = [f for f in REPLICA_FIGURES if (folder / f.png).is_file()]
    assert replicated_report(vane_dem.read_study(folder), figures=figures) == kept
