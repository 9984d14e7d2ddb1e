"""Every ``eq. (N)`` cited in the package names the paper's own N-th numbered equation.

The paper (``../shared/seed/paper.tex`` beside the checkout; the test skips cleanly when it is
absent) numbers its ``equation`` and ``align`` environments in order; ``\\nonumber`` rows of an
``align`` take no number. ``CITED`` says what each number the package cites must be: a
``\\label`` of the paper or a LaTeX fragment only that equation contains. Numbers nothing
should cite (the NMPC cost (13), beyond (16)) are left out, so a stale citation fails.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT.parent / "shared" / "seed" / "paper.tex"

#: cited number -> the paper's \label or a fragment unique to that equation (whitespace-free)
CITED = {
    1: r"}_{\bm{M}(\alpha)}",                      # thrust allocation M(alpha)
    2: r"f_1=\frac{\alphamg}{1+\alpha}",           # hover thrusts
    3: r"\label{eq:residual_yaw_torque}",
    4: r"\mathrm{FoV}_{\mathrm{eff}}",             # swept vertical envelope
    5: r"m\ddot{\bm{p}}",                          # translational dynamics
    6: r"\dot{\bm{q}}",                            # quaternion kinematics
    7: r"\bm{J}^{-1}",                             # rotational dynamics
    8: r"\label{eq:rotational_residual_model}",
    9: r"\bm{\eta}_D",                             # drag residual
    10: r"\bm{\eta}_{\omega}",                     # rotational residual
    11: r"\label{eq:nmpc_thrust_dynamics}",        # motor lag
    15: r"\bm{J}_{xy}",                           # INDI desired moment
    16: r"\bm{u}_{\mathrm{INDI}}",                 # INDI thrust command
}

CITATION = re.compile(r"[Ee]qs?\.\s*(\(?\d{1,2}\)?(?![\d°])"
                      r"(?:\s*(?:-|–|,|and|/)\s*\(?\d{1,2}\)?(?![\d°]))*)")


def numbered_equations(tex: str) -> list[str]:
    """Bodies of the paper's numbered equations in order (one entry per number)."""
    out = []
    env = re.compile(r"\\begin\{(equation|align)\}(.*?)\\end\{\1\}", re.S)
    for m in env.finditer(tex):
        body = re.sub(r"(?<!\\)%.*", "", m.group(2))
        if m.group(1) == "equation":
            rows = [body]
        else:
            rows = re.split(r"\\\\", body)
        for row in rows:
            if "\\nonumber" not in row and "\\notag" not in row:
                out.append(body)
    return out


def cited_numbers(text: str) -> set[int]:
    """Equation numbers cited as ``eq. (N)``, ``eqs. 5-8, 11``, ``eqs. (8), (10)``, ..."""
    found = set()
    for m in CITATION.finditer(text):
        parts = re.split(r"\s*(-|–|,|and|/)\s*", m.group(1))
        nums = [int(p.strip("()")) for p in parts[::2]]
        seps = parts[1::2]
        for i, n in enumerate(nums):
            found.add(n)
            if i and seps[i - 1] in "-–":
                found.update(range(nums[i - 1], n))
    return found


def package_texts() -> dict[str, str]:
    files = sorted((ROOT / "spinid").rglob("*.py")) + [ROOT / "README.md"]
    return {str(f.relative_to(ROOT)): f.read_text(encoding="utf-8") for f in files}


@pytest.fixture(scope="module")
def paper_equations() -> list[str]:
    if not PAPER.is_file():
        pytest.skip(f"paper not available ({PAPER} absent)")
    return [re.sub(r"\s+", "", b) for b in numbered_equations(PAPER.read_text(encoding="utf-8"))]


def test_citation_parser_expands_ranges_and_lists():
    assert cited_numbers("eqs. (5)-(8) and eq. 11") == {5, 6, 7, 8, 11}
    assert cited_numbers("(eqs. 8, 10; see eq. 4, 109 deg)") == {4, 8, 10}
    assert cited_numbers("eqs. (5)/(9), Eq. (1)") == {1, 5, 9}


def test_table_matches_the_papers_numbering(paper_equations):
    for n, fragment in CITED.items():
        hits = [i + 1 for i, body in enumerate(paper_equations) if fragment in body]
        assert hits == [n], f"{fragment!r} is in the paper's equation(s) {hits}, not ({n})"


def test_every_cited_equation_is_known(paper_equations):
    for name, text in package_texts().items():
        for n in sorted(cited_numbers(text)):
            assert n in CITED, f"{name} cites eq. ({n}), which CITED does not describe"
            assert n <= len(paper_equations), f"{name} cites eq. ({n}); the paper has "\
                f"{len(paper_equations)} numbered equations"
