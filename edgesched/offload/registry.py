"""Offloading policies by CLI name (``--offload``), side by side in this package."""

POLICIES: dict[str, str] = {
    "lp": "edgesched.offload.lp:LpOffload",
    "maddpg": "edgesched.offload.maddpg:make_stage",
}
