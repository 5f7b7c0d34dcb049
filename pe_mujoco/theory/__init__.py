"""The paper's judgement of a run: every guarantee of Theorems 2 and 3 against a trajectory
(``guarantees``), the run's ``summary.json`` (``summary``) and the ideal-vs-physical comparison
(``compare``). Imports ``spec`` and ``controllers``, never an engine.
"""
