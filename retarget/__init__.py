"""retarget: 21-point hand keypoint clips to arm + hand joint trajectories (Pinocchio + CasADi/IPOPT)."""

from retarget.errors import RetargetError

__all__ = ["RetargetError"]
