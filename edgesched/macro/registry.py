"""Macro-adjustment policies by CLI name (``--macro``), side by side in this package."""

POLICIES: dict[str, str] = {
    "none": "edgesched.macro.none:NoMacro",
    "heuristic": "edgesched.macro.heuristic:HeuristicMacro",
    "llm": "edgesched.macro.llm.stage:LlmMacro",
}
