"""Studies declare themselves: each table, claims table and figure of the thesis, and the
study table of any env, is a :class:`~ctrl_bench.studies.base.Study` declared in a study
module beside its scenario (``ctrl_bench/scenarios/*_studies.py``) or here
(:mod:`ctrl_bench.studies.generic_studies`); :mod:`ctrl_bench.studies.registry` collects them
and ``ctrl-bench table``, ``plot`` and ``report`` read them there.

- :mod:`ctrl_bench.studies.base`: :class:`~ctrl_bench.studies.base.Study`,
  :class:`~ctrl_bench.studies.base.Figure`, :class:`~ctrl_bench.studies.base.Select` (a
  declarative choice of runs), :class:`~ctrl_bench.studies.base.Options`,
  :class:`~ctrl_bench.studies.base.Found` (the runs under a folder);
- :mod:`ctrl_bench.studies.table`: the structured table and its Markdown, LaTeX, CSV and HTML
  renderings;
- :mod:`ctrl_bench.studies.registry`: where the declarations are found (a user's module can add
  its own: see there).
"""
