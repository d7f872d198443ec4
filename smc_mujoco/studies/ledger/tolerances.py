"""The tolerances the ledgers judge with, each defined once: the paper's ledger, ``check`` and the readings study.

Plain numbers, cheap to import.
"""

from __future__ import annotations

#: Appendix numbers "survive" when within the rounding the paper prints them with: computed vs printed h
#: may differ by the paper's rounding of intermediate terms (0.2 %; claim 1, the readings study).
H_RTOL = 2e-3
#: Periodic steady state: max|e(t) - e(t - P)| over the last period, relative to the orbit's amplitude
#: (claim 4 of the paper's ledger, the periodicity claim of ``check``).
PERIODIC_RTOL = 1e-3
#: Tracking as Fig. 6 shows it: |e1| <= 5 % of |e1(0)| and |e2| <= 5 % of |s(0)| from then on (3 time
#: constants 1/lambda), within the paper's 0.12 s plus 10 % read off the figure (claim 7, the readings study).
TRACK_FRAC, TRACK_READ_TOL = 0.05, 0.10
#: Recorded-sample spacing of the box batches, s (statistics are exact over every step anyway; the paper's
#: ledger and ``check``).
BOX_SAMPLE_DT = 1e-3
