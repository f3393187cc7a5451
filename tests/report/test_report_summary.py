"""The summary's plain reading of each check (report/summary.py): the numbers of the row, and where those do not
show why a check is undecided or failed, the note that says it."""

from gg_taichi.report.common import FAILS, Check
from gg_taichi.report.summary import reading


def test_a_pass_quotes_its_numbers():
    c = Check("haff-law", "pass", expected=31.8, measured=32.1, error=1.1, tolerance=3.0, reason="tau0 from OLS; x")
    assert reading(c) == "Yes: cools as Haff's law predicts (Eq. 1): tau0 = 32.1 +- 1.1 against 31.8 from kinetic theory."


def test_an_inconclusive_check_says_what_would_decide_it():
    c = Check("haff-law", "inconclusive", expected=31.8, measured=33.0, error=0.5, tolerance=4.7,
              reason="inconclusive: about 6 replicas resolve this; 4 give a 9.22-sigma Student-t level. tau0 from OLS")
    assert reading(c).endswith("against 31.8 from kinetic theory (about 6 replicas resolve this; 4 give a 9.22-sigma "
                               "Student-t level)."), reading(c)


def test_a_fail_whose_numbers_do_not_show_why_quotes_its_note():
    note = f"{FAILS}not logarithmic: a power law fits <R^2> better (chi2/dof 1.1 against 7.3 for the log law)"
    c = Check("log-msd", "fail", expected=7.0, measured=7.1, error=0.2, tolerance=0.9, reason=f"{note}. slope of ...")
    assert reading(c).startswith("No: spreads logarithmically in time"), reading(c)
    assert reading(c).endswith("(not logarithmic: a power law fits <R^2> better (chi2/dof 1.1 against 7.3 for the "
                               "log law))."), reading(c)
    # a fail that its numbers show needs no note
    plain = Check("haff-law", "fail", expected=31.8, measured=45.0, error=1.0, tolerance=3.0, reason="tau0 from OLS")
    assert reading(plain) == "No: cools as Haff's law predicts (Eq. 1): tau0 = 45 +- 1 against 31.8 from kinetic theory."
