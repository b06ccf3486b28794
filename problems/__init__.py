"""Scenario files shipped with drake-imit (installed as ``drake_imit.problems``)."""
