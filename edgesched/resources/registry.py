"""Resource policies by CLI name (``--resources``), side by side in this package."""

POLICIES: dict[str, str] = {
    "static": "edgesched.resources.static:StaticResources",
    "uniform": "edgesched.resources.uniform:UniformResources",
    "ddpg": "edgesched.resources.ddpg:make_stage",
}
