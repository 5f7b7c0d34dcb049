"""What a person looks at: paper-layout figures (``plots``), rerun recordings (``recording``),
headless videos (``video``) and their overlays (``overlay``). Reads trajectories, summaries and
verdicts from the floors below; never runs an engine itself.
"""
