"""Measurements of the env itself, above the env, the drivers and the agents and below
the CLIs: throughput and cost tables (``urbandrive bench``), the soak (``urbandrive
soak``) and the renderer's contact sheet (``urbandrive render-demo``)."""
