"""Studies: many (agent, town, seed) runs from one YAML, resumable, archived, reported.

- :mod:`~urbandrive.study.spec`: the study config and its run specs;
- :mod:`~urbandrive.study.runner`: runs them in child processes, with signals;
- :mod:`~urbandrive.study.child`: those processes, each on one run directory;
- :mod:`~urbandrive.study.archive`: the committed raw files of finished runs;
- :mod:`~urbandrive.study.report`: summary.json, table.md and curves from the archive.
"""
