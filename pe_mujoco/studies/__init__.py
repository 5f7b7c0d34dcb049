"""Work made of many runs: the run service (``runs``: one scenario through an engine, its
summary and outputs), sweeps (``sweep/``), falsification (``falsify/``) and the paper
reproduction with its HTML page (``reproduce/``).
"""
