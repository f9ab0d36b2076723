"""Trajectory policies by CLI name (``--trajectory``), side by side in this package."""

POLICIES: dict[str, str] = {
    "hover": "edgesched.trajectory.hover:HoverTrajectory",
    "socp": "edgesched.trajectory.socp.stage:SocpTrajectory",
    "socp-fixed-alt": "edgesched.trajectory.socp.stage:SocpFixedAltitude",
    "socp-distributed": "edgesched.trajectory.distributed:SocpDistributed",
    "madqn": "edgesched.trajectory.madqn:make_stage",
    "madqn-fixed-alt": "edgesched.trajectory.madqn:make_fixed_altitude_stage",
}
